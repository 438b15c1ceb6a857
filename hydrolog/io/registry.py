"""Format detection and reader / writer dispatch.

Reading picks the format from the path: a folder with ``metadata.yaml`` is a ROS 2 bag
(sqlite3 or mcap storage); otherwise the suffix decides (``.csv`` is looked into: hydrolog's
own CSV has a ``t`` column, python-can's CSV starts ``timestamp,arbitration_id``, anything
else is a QUARC CSV with time in the first column).  Writing picks it from the suffix, or
from ``format`` (needed for ROS 2 bags, which are folders: a path without a suffix is a ROS 2
bag with MCAP storage, ``format="ros2-sqlite3"`` gives sqlite3 storage).

Formats: csv, mcap, bag (ROS 1), ros2 (ROS 2 bag folder), db3 (a bare ROS 2 sqlite3 file),
mat (QUARC MAT v4/v5), quarc-csv, can (.log candump, .asc, .blf, .trc, can-csv); read only:
spill (``.spill``, a live record written as the run went, :mod:`hydrolog.io.spill`).
"""

from __future__ import annotations

import importlib
from pathlib import Path

from hydrolog.errors import LogReadError, LogWriteError
from hydrolog.io.log import Log

#: format -> "module:function" (imported only when used)
READERS = {
    "csv": "hydrolog.io.csvlog:read_csv_log",
    "quarc-csv": "hydrolog.io.csvlog:read_quarc_csv",
    "mcap": "hydrolog.io.mcaplog:read_mcap_log",
    "bag": "hydrolog.io.bags:read_bag_log",
    "ros2": "hydrolog.io.bags:read_bag_log",
    "db3": "hydrolog.io.bags:read_bag_log",
    "mat": "hydrolog.io.matlog:read_mat_log",
    "can": "hydrolog.io.canlog:read_can_log",
    "spill": "hydrolog.io.spill:read_spill_log",
}
WRITERS = {
    "csv": "hydrolog.io.csvlog:write_csv_log",
    "mcap": "hydrolog.io.mcaplog:write_mcap_log",
    "bag": "hydrolog.io.bags:write_ros1_bag",
    "ros2": "hydrolog.io.bags:write_ros2_bag_mcap",
    "ros2-mcap": "hydrolog.io.bags:write_ros2_bag_mcap",
    "ros2-sqlite3": "hydrolog.io.bags:write_ros2_bag_sqlite3",
    "mat": "hydrolog.io.matlog:write_mat_log",
    "candump": "hydrolog.io.canlog:write_can_log",
    "asc": "hydrolog.io.canlog:write_can_log",
    "blf": "hydrolog.io.canlog:write_can_log",
    "trc": "hydrolog.io.canlog:write_can_log",
}
_READ_SUFFIX = {".csv": "csv", ".mcap": "mcap", ".bag": "bag", ".db3": "db3", ".mat": "mat",
                ".log": "can", ".asc": "can", ".blf": "can", ".trc": "can",
                ".spill": "spill"}
_WRITE_SUFFIX = {".csv": "csv", ".mcap": "mcap", ".bag": "bag", ".mat": "mat", ".log": "candump",
                 ".asc": "asc", ".blf": "blf", ".trc": "trc", "": "ros2"}


def read_suffixes() -> tuple[str, ...]:
    """File suffixes a reader is known for (``.csv``, ``.mcap``, ``.bag``, ...), sorted."""
    return tuple(sorted(_READ_SUFFIX))


def _load(target: str):
    mod, attr = target.split(":")
    return getattr(importlib.import_module(mod), attr)


def _sniff_csv(p: Path) -> str:
    try:
        with open(p, "rb") as f:
            head = f.readline(4096).decode("utf-8", "replace").strip().lstrip("\ufeff")
    except OSError as err:
        raise LogReadError(f"{p}: {err}") from err
    cols = [c.strip().strip('"') for c in head.split(",")]
    if cols[:2] == ["timestamp", "arbitration_id"]:
        return "can"
    if "t" in cols:
        return "csv"
    return "quarc-csv"


def detect_format(path) -> str:
    """The reader format of ``path`` (see the module docstring)."""
    p = Path(path)
    if not p.exists():
        raise LogReadError(f"{p}: no such file or folder")
    if p.is_dir():
        if (p / "metadata.yaml").is_file():
            return "ros2"
        raise LogReadError(f"{p}: a folder, but not a ROS 2 bag (no metadata.yaml)")
    suffix = p.suffix.lower()
    if suffix == ".csv":
        return _sniff_csv(p)
    fmt = _READ_SUFFIX.get(suffix)
    if fmt is None:
        raise LogReadError(f"{p}: unknown log format '{suffix or '(no suffix)'}'; known: "
                           f"{', '.join(sorted(_READ_SUFFIX))} and ROS 2 bag folders")
    return fmt


def read_log(path, channel_map=None) -> Log:
    """Read any supported log into the canonical :class:`Log`.

    path : file or ROS 2 bag folder
    channel_map : None (the format's default map), a map name in recipes/maps/, a path, or a
        :class:`hydrolog.io.channelmap.ChannelMap`
    """
    p = Path(path)
    fmt = detect_format(p)
    return _load(READERS[fmt])(p, channel_map)


def write_format(path, format: str | None = None) -> str:
    p = Path(path)
    if format is not None:
        if format not in WRITERS:
            raise LogWriteError(f"{p}: unknown output format '{format}'; known: {', '.join(WRITERS)}")
        return format
    fmt = _WRITE_SUFFIX.get(p.suffix.lower())
    if fmt is None:
        raise LogWriteError(f"{p}: cannot write format '{p.suffix}'; known suffixes: "
                            f"{', '.join(s for s in _WRITE_SUFFIX if s)} or none (ROS 2 bag folder)")
    return fmt


def write_log(log: Log, path, format: str | None = None) -> Path:
    """Write ``log`` in the format that ``path``'s suffix (or ``format``) names, atomically."""
    p = Path(path)
    fmt = write_format(p, format)
    if p.parent and not p.parent.exists():
        raise LogWriteError(f"{p}: folder {p.parent} does not exist")
    _load(WRITERS[fmt])(log, p)
    return p
