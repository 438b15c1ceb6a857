"""Writing a live record from its spill (docs/live.md, "The record"): the log's bytes are those
the same rows write from memory, CSV a block of rows at a time, every other format from the
rows read whole (its writer takes a whole :class:`~hydrolog.io.log.Log`)."""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np

from hydrolog.errors import LogWriteError
from hydrolog.io.csvlog import write_csv_blocks
from hydrolog.io.log import Log, LogMeta, canonical_order
from hydrolog.io.registry import write_format, write_log
from hydrolog.io.spill import SpillInfo, iter_spill, kept_columns, read_spill, record_frame


def write_spill_log(info: SpillInfo, path, meta: LogMeta, extra: Mapping[str, np.ndarray] | None = None,
                    format: str | None = None) -> Path:
    """Write the spill's rows as the log at ``path`` (format from the suffix or ``format``):
    the bytes ``write_log(Log(record_frame(rows) + extra, meta), path)`` writes.

    CSV is written a block of rows at a time (memory: one block); every other writer takes
    a whole :class:`~hydrolog.io.log.Log`, so the rows are read into memory first.

    extra : column name -> (N,) array put beside the spill's columns (the emulator's m_true)
    """
    extra = dict(extra or {})
    fmt = write_format(path, format)
    if fmt != "csv":
        frame = record_frame(read_spill(info.path)[1][: info.rows], info.columns)
        for c, v in extra.items():
            frame[c] = v
        return write_log(Log(frame, meta), path, format=fmt)
    keep = kept_columns(info)
    names = keep + [c for c in extra if c not in keep]
    order = canonical_order(names)
    pick = [info.columns.index(c) for c in keep]
    perm = [names.index(c) for c in order]

    def blocks():
        k = 0
        for block in iter_spill(info):
            cols = [block[:, pick]] + [np.asarray(extra[c], float)[k:k + len(block), None]
                                       for c in names[len(keep):]]
            k += len(block)
            yield np.hstack(cols)[:, perm]

    path = Path(path)
    if path.parent and not path.parent.exists():
        raise LogWriteError(f"{path}: folder {path.parent} does not exist")
    write_csv_blocks(path, order, blocks(), meta)
    return path
