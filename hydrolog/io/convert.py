"""Read any log, write it in another format, and say what the target format cannot carry."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import pandas as pd

from hydrolog.io.registry import read_log, write_format, write_log

#: formats that carry only the columns their map or DBC places
_CAN = ("candump", "asc", "blf", "trc")


@dataclass(frozen=True)
class ConvertResult:
    """What :func:`convert_log` wrote.

    columns : columns the output carries; dropped : columns the format cannot carry
    issues : what the reader found in the input; warnings : what it could not read (a damaged
    input: docs/reading.md)
    stats : input, output, format, rows, duration_s
    """

    columns: tuple[str, ...]
    dropped: tuple[str, ...]
    issues: tuple[str, ...]
    stats: Mapping[str, Any] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    def to_frame(self) -> pd.DataFrame:
        """One row per input column: carried or not."""
        return pd.DataFrame({"column": list(self.columns) + list(self.dropped),
                             "carried": [True] * len(self.columns) + [False] * len(self.dropped)})

    def to_dict(self) -> dict[str, Any]:
        return {**dict(self.stats), "columns": list(self.columns), "dropped": list(self.dropped),
                "issues": list(self.issues), "warnings": list(self.warnings)}


def carried_columns(columns, fmt: str) -> list[str]:
    """The columns a writer of ``fmt`` keeps (CAN: the DBC's signals; others: all)."""
    if fmt not in _CAN:
        return list(columns)
    from hydrolog.io.canlog import signal_plan, load_dbc
    from hydrolog.io.channelmap import resolve_map

    cmap = resolve_map(None, "can_default")
    db, path = load_dbc(cmap)
    plan, _ = signal_plan(db, cmap, path)
    placed = {s.channel for _, specs in plan.values() for s in specs}
    return [c for c in columns if c == "t" or c in placed]


def convert_log(src, dst, channel_map=None, format: str | None = None) -> ConvertResult:
    """Read ``src`` (with ``channel_map``) and write it to ``dst`` (format from the suffix or
    ``format``)."""
    fmt = write_format(dst, format)
    log = read_log(src, channel_map)
    write_log(log, dst, format=fmt)
    kept = carried_columns(log.frame.columns, fmt)
    return ConvertResult(columns=tuple(kept),
                         dropped=tuple(c for c in log.frame.columns if c not in kept),
                         issues=tuple(log.meta.issues), warnings=tuple(log.meta.warnings),
                         stats={"input": str(src), "output": str(Path(dst)), "format": fmt,
                                "rows": len(log), "duration_s": log.duration})
