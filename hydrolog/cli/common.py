"""Helpers shared by the click commands: rig loading, JSON printing (options: cli/options.py)."""

from __future__ import annotations

import json

import click


def rig_option_value(value):
    """Load a rig from a path or a recipe name (``lab4dof``)."""
    from hydrolog.rig import load_rig

    from hydrolog.cli.options import DEFAULT_RIG

    return load_rig(value or DEFAULT_RIG)


def _clean(obj):
    """JSON-safe copy: NaN and inf become null, numpy scalars become Python numbers (the report
    code's :func:`hydrolog.report.render.jsonable`, one implementation for every JSON we write)."""
    from hydrolog.report.render import jsonable

    return jsonable(obj)


def dumps(obj) -> str:
    return json.dumps(_clean(obj), indent=2, allow_nan=False)


def echo_json(obj) -> None:
    click.echo(dumps(obj))
