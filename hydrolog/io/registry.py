"""Suffix -> reader / writer dispatch."""

from __future__ import annotations

from pathlib import Path

from hydrolog.errors import LogReadError, LogWriteError
from hydrolog.io.log import Log


def _csv_read(path, channel_map=None):
    from hydrolog.io.csvlog import read_csv_log

    return read_csv_log(path, channel_map)


def _csv_write(log, path):
    from hydrolog.io.csvlog import write_csv_log

    return write_csv_log(log, path)


READERS = {".csv": _csv_read}
WRITERS = {".csv": _csv_write}


def read_log(path, channel_map=None) -> Log:
    """Read any supported log into the canonical :class:`Log`."""
    p = Path(path)
    if not p.exists():
        raise LogReadError(f"{p}: no such file or folder")
    suffix = p.suffix.lower()
    reader = READERS.get(suffix)
    if reader is None:
        raise LogReadError(f"{p}: unknown log format '{suffix or '(no suffix)'}'; "
                           f"known: {', '.join(sorted(READERS))}")
    return reader(p, channel_map)


def write_log(log: Log, path) -> Path:
    """Write ``log`` in the format that ``path``'s suffix names (atomically)."""
    p = Path(path)
    writer = WRITERS.get(p.suffix.lower())
    if writer is None:
        raise LogWriteError(f"{p}: cannot write format '{p.suffix or '(no suffix)'}'; "
                            f"known: {', '.join(sorted(WRITERS))}")
    writer(log, p)
    return p
