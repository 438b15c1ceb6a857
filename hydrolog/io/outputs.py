"""Outputs never destroy inputs: the check every command runs on ``-o`` before any work.

:func:`check_output` refuses an output that would replace, or write inside, one of the inputs
(the log itself, its ``.meta.json`` sidecar, a ROS 2 bag folder, a rig or map file), or that
would replace a folder holding an input; and it proves the output's folder writable by
creating and removing a file there -- which holds for root too, where permission bits alone
say nothing (a read-only mount, a path under a file).  The writing itself is
:mod:`hydrolog.io.atomic`'s (docs/cli.md, "Output safety").
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Iterable

from hydrolog.errors import LogWriteError

#: formats whose output is a folder (a ROS 2 bag)
FOLDER_FORMATS = ("ros2", "ros2-mcap", "ros2-sqlite3")


def _is_bag_folder(p: Path) -> bool:
    return p.is_dir() and (p / "metadata.yaml").is_file()


def _sidecars(p: Path) -> list[Path]:
    """The metadata sidecars a log at ``p`` has (CSV ``x.meta.json``, CAN ``x.log.meta.json``)."""
    from hydrolog.io.canlog import meta_path as can_meta
    from hydrolog.io.csvlog import meta_path as csv_meta

    return [csv_meta(p), can_meta(p)]


def written_paths(path, format: str | None = None) -> list[Path]:
    """Every path that writing a log to ``path`` creates or replaces (the log and its sidecar).

    Raises LogWriteError when ``path``'s suffix names no format hydrolog writes.
    """
    from hydrolog.io.canlog import meta_path as can_meta
    from hydrolog.io.csvlog import meta_path as csv_meta
    from hydrolog.io.registry import write_format

    p = Path(path)
    fmt = write_format(p, format)
    if fmt == "csv":
        return [p, csv_meta(p)]
    if fmt in ("candump", "asc", "blf", "trc"):
        return [p, can_meta(p)]
    return [p]


def _inputs(inputs: Iterable) -> list[Path]:
    out = []
    for raw in inputs:
        if raw is None or raw == "":
            continue
        p = Path(raw)
        if not p.exists():  # a recipe name (lab4dof) or a missing file: the reader says so
            continue
        out.append(p.resolve())
        if p.is_file():
            out += [s.resolve() for s in _sidecars(p) if s.is_file()]
    return out


def _inside(a: Path, b: Path) -> bool:
    """``a`` is ``b`` or lies under it (both resolved)."""
    return a == b or b in a.parents


def _probe(folder: Path, output: Path, flag: str) -> None:
    """Create and remove a file in ``folder``: the one test of writability that root obeys too."""
    try:
        fd, name = tempfile.mkstemp(prefix=".hydrolog-probe-", dir=folder)
        os.close(fd)
        os.unlink(name)
    except OSError as err:
        raise LogWriteError(f"{flag} {output}: folder {folder} is not writable "
                            f"({err.strerror or err})") from err


def _existing_ancestor(p: Path) -> Path:
    for q in [p, *p.parents]:
        if q.exists():
            return q
    return Path(".")  # pragma: no cover - the root exists


def check_output(output, inputs: Iterable = (), *, kind: str = "log", format: str | None = None,
                 flag: str = "-o", writes: Iterable[str] = ()) -> None:
    """Refuse ``output`` before any work when writing it could destroy an input or cannot work.

    Parameters
    ----------
    output : path the command writes
    kind : "log" (a log writer: ``format`` or the suffix picks it, a ROS 2 bag is a folder),
        "file" (one plain file: a rig file, a URDF) or "folder" (a folder the command fills:
        report, batch, study; created if missing)
    inputs : every path the command reads (logs, bag folders, rig, map, settings files); names
        that are not existing paths are ignored
    flag : the option's name, for the message
    writes : for ``kind='folder'``, the file names the command writes inside the folder

    Raises
    ------
    LogWriteError
        The output is an input, lies inside an input's bag folder, would replace a folder that
        holds an input, is a file where a folder is needed (or the reverse), or its folder is
        missing or not writable.
    """
    out = Path(output)
    ins = _inputs(inputs)
    if kind == "folder":
        res = out.resolve()
        if out.exists() and not out.is_dir():
            raise LogWriteError(f"{flag} {out}: is a file, and this command writes a folder")
        for i in ins:
            for bag in (q for q in [i, *i.parents] if _is_bag_folder(q)):
                if _inside(res, bag):
                    raise LogWriteError(f"{flag} {out}: lies inside the input bag folder {bag}; write elsewhere")
            for name in writes:
                if res / name == i:
                    raise LogWriteError(f"{flag} {out}: writing {name} there would replace the input {i}")
        base = _existing_ancestor(out)
        if not base.is_dir():
            raise LogWriteError(f"{flag} {out}: {base} is a file, not a folder")
        _probe(base, out, flag)
        return

    if kind == "log":
        from hydrolog.io.registry import write_format

        fmt = write_format(out, format)
        fmt_folder = fmt in FOLDER_FORMATS
        targets = [p.resolve() for p in written_paths(out, fmt)]
    else:
        fmt_folder, targets = False, [out.resolve()]
    for w in targets:
        for i in ins:
            if w == i:
                raise LogWriteError(f"{flag} {out}: is the input {i}; refusing to overwrite an input "
                                    f"(write to another name)")
            if _inside(w, i):
                raise LogWriteError(f"{flag} {out}: lies inside the input {i}; write elsewhere")
            if _inside(i, w):
                raise LogWriteError(f"{flag} {out}: writing it would replace {w}, which holds the input {i}")
    parent = out.parent
    if not parent.exists():
        raise LogWriteError(f"{flag} {out}: folder {parent} does not exist")
    if not parent.is_dir():
        raise LogWriteError(f"{flag} {out}: {parent} is a file, not a folder")
    if out.exists():
        if fmt_folder and not _is_bag_folder(out):
            raise LogWriteError(f"{flag} {out}: exists and is not a ROS 2 bag; not overwriting it")
        if not fmt_folder and out.is_dir():
            raise LogWriteError(f"{flag} {out}: is a folder; not replacing it with a file")
    _probe(parent, out, flag)
