"""Shared options are declared once: the same flag has one type and one default in every command,
and the checks of hydrolog/cli/options.py hold (docs/cli.md)."""

import math
from pathlib import Path

import click
import pytest
from hypothesis import given, strategies as st

from hydrolog.cli import options
from hydrolog.cli.main import COMMANDS, cli

SHARED = ("--rig", "--map", "--controller", "--json", "--seed", "--rig-seed", "--duration", "--load-mass",
          "--load-schedule", "-o", "--jobs", "--fail-if", "--interface", "--bitrate", "--dbc", "--settings")


def _commands():
    for name in COMMANDS:
        cmd = cli.get_command(click.Context(cli), name)
        subs = [cmd] if not isinstance(cmd, click.Group) else [cmd, *cmd.commands.values()]
        yield from ((f"{name} {c.name}" if c is not cmd else name, c) for c in subs)


def _params():
    out = {}
    for label, cmd in _commands():
        for p in cmd.params:
            for flag in p.opts:
                if flag in SHARED:
                    out.setdefault(flag, []).append((label, p))
    return out


def test_each_shared_flag_has_one_type_and_one_default():
    found = _params()
    assert len(found["--rig"]) >= 10 and len(found["--controller"]) >= 6
    for flag, uses in found.items():
        kinds = {type(p.type).__name__ for _, p in uses}
        assert len(kinds) == 1, (flag, {label: type(p.type).__name__ for label, p in uses})
        if flag in ("-o", "--load-mass", "--jobs", "--controller"):  # defaults that say what the command does
            continue
        defaults = {repr(p.default) for _, p in uses}
        assert len(defaults) == 1, (flag, {label: p.default for label, p in uses})
    assert {p.default for _, p in found["--rig"]} == {options.DEFAULT_RIG}
    assert {p.default for _, p in found["--controller"]} <= {None, options.DEFAULT_CONTROLLER}


def test_no_command_module_declares_a_shared_flag_itself():
    root = Path(options.__file__).parent
    for f in root.glob("*.py"):
        if f.name == "options.py":
            continue
        text = f.read_text()
        for flag in SHARED:
            assert f'click.option("{flag}"' not in text, (f.name, flag)


@given(st.floats(allow_nan=True, allow_infinity=True))
def test_finite_accepts_exactly_the_finite_numbers_in_range(x):
    t = options.Finite(0.0, 10.0, lo_open=True)
    ok = math.isfinite(x) and 0 < x <= 10
    if ok:
        assert t.convert(x, None, None) == x
        assert t.convert(repr(x), None, None) == x
    else:
        with pytest.raises(click.BadParameter):
            t.convert(repr(x), None, None)


def test_a_registered_controller_is_a_valid_choice(monkeypatch):
    from hydrolog.control import base

    monkeypatch.setitem(base.CONTROLLERS, "mine", "x:y")
    assert options.ControllerChoice().convert("mine", None, None) == "mine"
    with pytest.raises(click.BadParameter):
        options.ControllerChoice().convert("lqr", None, None)
