"""Read any log, write it in another format, and say what the target format cannot carry."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hydrolog.io.registry import read_log, write_format, write_log

#: formats that carry only the columns their map or DBC places
_CAN = ("candump", "asc", "blf", "trc")


def carried_columns(columns, fmt: str) -> list[str]:
    """The columns a writer of ``fmt`` keeps (CAN: the DBC's signals; others: all)."""
    if fmt not in _CAN:
        return list(columns)
    from hydrolog.io.canlog import _plan, load_dbc
    from hydrolog.io.channelmap import resolve_map

    cmap = resolve_map(None, "can_default")
    db, path = load_dbc(cmap)
    plan, _ = _plan(db, cmap, path)
    placed = {s.channel for _, specs in plan.values() for s in specs}
    return [c for c in columns if c == "t" or c in placed]


def convert_log(src, dst, channel_map=None, format: str | None = None) -> dict[str, Any]:
    """Read ``src`` (with ``channel_map``) and write it to ``dst``; returns what was written."""
    fmt = write_format(dst, format)
    log = read_log(src, channel_map)
    write_log(log, dst, format=fmt)
    kept = carried_columns(log.frame.columns, fmt)
    return {"input": str(src), "output": str(Path(dst)), "format": fmt, "rows": len(log),
            "duration_s": log.duration, "columns": kept,
            "dropped": [c for c in log.frame.columns if c not in kept],
            "issues": list(log.meta.issues)}
