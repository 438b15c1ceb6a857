"""Helpers shared by the click commands: rig loading, atomic output, JSON printing."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import click

from hydrolog.errors import LogWriteError


def rig_option_value(value):
    """Load a rig from a path or a recipe name (``lab4dof``)."""
    from hydrolog.rig import load_rig

    return load_rig(value or "lab4dof")


def atomic_path(path: str | os.PathLike) -> tuple[Path, Path]:
    """(final, temporary) paths: write to the temporary one, then ``os.replace`` it."""
    final = Path(path)
    if final.parent and not final.parent.exists():
        raise LogWriteError(f"{final}: folder {final.parent} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{final.name}.", suffix=".tmp", dir=final.parent or ".")
    os.close(fd)
    return final, Path(tmp)


def write_text_atomic(path, text: str) -> None:
    final, tmp = atomic_path(path)
    try:
        tmp.write_text(text)
        os.replace(tmp, final)
    except OSError as err:
        tmp.unlink(missing_ok=True)
        raise LogWriteError(f"{final}: {err}") from err


def _clean(obj):
    """JSON-safe copy: NaN and inf become null, numpy scalars become Python numbers (the report
    code's :func:`hydrolog.report.render.jsonable`, one implementation for every JSON we write)."""
    from hydrolog.report.render import jsonable

    return jsonable(obj)


def dumps(obj) -> str:
    return json.dumps(_clean(obj), indent=2, allow_nan=False)


def echo_json(obj) -> None:
    click.echo(dumps(obj))
