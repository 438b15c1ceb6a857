"""Helpers shared by the click commands: rig loading, atomic output, JSON printing."""

from __future__ import annotations

import json
from pathlib import Path

import click

from hydrolog.errors import LogWriteError


def rig_option_value(value):
    """Load a rig from a path or a recipe name (``lab4dof``)."""
    from hydrolog.rig import load_rig

    return load_rig(value or "lab4dof")


def write_text_atomic(path, text: str) -> None:
    """Write ``text`` under a temporary name, then rename it to ``path`` (an output the user
    named: its folder must exist, we do not create it)."""
    from hydrolog.io.atomic import atomic_file

    final = Path(path)
    if final.parent and not final.parent.exists():
        raise LogWriteError(f"{final}: folder {final.parent} does not exist")
    with atomic_file(final) as tmp:
        tmp.write_text(text)


def _clean(obj):
    """JSON-safe copy: NaN and inf become null, numpy scalars become Python numbers (the report
    code's :func:`hydrolog.report.render.jsonable`, one implementation for every JSON we write)."""
    from hydrolog.report.render import jsonable

    return jsonable(obj)


def dumps(obj) -> str:
    return json.dumps(_clean(obj), indent=2, allow_nan=False)


def echo_json(obj) -> None:
    click.echo(dumps(obj))
