"""Writing a live record from its spill (docs/live.md, "The record"): the log's bytes are those
the same rows write from memory; CSV and MCAP a block of rows at a time, every other format from
the rows read whole (its writer takes a whole :class:`~hydrolog.io.log.Log`)."""

from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np
import pandas as pd

from hydrolog.errors import LogWriteError
from hydrolog.io.csvlog import write_csv_blocks
from hydrolog.io.log import Log, LogMeta, canonical_order
from hydrolog.io.registry import write_format, write_log
from hydrolog.io.mcaplog import write_mcap_frames
from hydrolog.io.spill import SpillInfo, iter_spill, kept_columns


def write_spill_log(info: SpillInfo, path, meta: LogMeta, extra: Mapping[str, np.ndarray] | None = None,
                    format: str | None = None) -> Path:
    """Write the spill's rows as the log at ``path`` (format from the suffix or ``format``):
    the bytes ``write_log(Log(record_frame(rows) + extra, meta), path)`` writes.

    CSV and MCAP are written a block of rows at a time (memory: one block,
    :data:`hydrolog.io.spill.BLOCK_ROWS` rows); the other writers (ROS 1 and 2 bags, MAT, CAN
    logs) take a whole :class:`~hydrolog.io.log.Log`, so the rows are read into memory first.

    extra : column name -> (N,) array put after the spill's columns (the emulator's m_true;
        no name of the spill's own)
    """
    extra = dict(extra or {})
    fmt = write_format(path, format)
    keep = kept_columns(info)
    if set(extra) & set(info.columns):
        raise ValueError(f"extra columns {sorted(set(extra) & set(info.columns))} are the spill's own")
    names = keep + list(extra)
    pick = [info.columns.index(c) for c in keep]

    def blocks():
        """The rows, ``names``' columns, a block at a time."""
        k = 0
        for block in iter_spill(info):
            yield np.hstack([block[:, pick]] + [np.asarray(extra[c], float)[k:k + len(block), None] for c in extra])
            k += len(block)

    path = Path(path)
    if path.parent and not path.parent.exists():
        raise LogWriteError(f"{path}: folder {path.parent} does not exist")
    if fmt == "csv":
        order = canonical_order(names)
        perm = [names.index(c) for c in order]
        write_csv_blocks(path, order, (b[:, perm] for b in blocks()), meta)
    elif fmt == "mcap":
        write_mcap_frames((pd.DataFrame(b, columns=names) for b in blocks()), meta, path)
    else:
        parts = list(blocks())
        table = np.vstack(parts) if parts else np.zeros((0, len(names)))
        write_log(Log(pd.DataFrame(table, columns=names), meta), path, format=fmt)
    return path
