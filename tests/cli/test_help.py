"""Every command answers --help, and `hydrolog --help` lists them all without importing them."""

import subprocess
import sys

import click
import pytest
from click.testing import CliRunner

from hydrolog.cli.main import COMMANDS, cli


def _all_commands():
    out = []
    for name in COMMANDS:
        cmd = cli.get_command(click.Context(cli), name)
        out.append([name])
        if isinstance(cmd, click.Group):
            out += [[name, sub] for sub in cmd.list_commands(click.Context(cmd))]
    return out


@pytest.mark.parametrize("words", _all_commands(), ids=" ".join)
def test_every_command_has_help(words):
    res = CliRunner().invoke(cli, words + ["--help"])
    assert res.exit_code == 0, res.output
    assert "Usage:" in res.output and len(res.output.splitlines()) > 3


def test_top_level_help_lists_every_command_and_stays_light():
    code = ("import sys; from hydrolog.cli.main import main\n"
            "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
            "heavy = [m for m in ('matplotlib', 'rosbags', 'mcap', 'scipy', 'pandas', 'can') if m in sys.modules]\n"
            "print('HEAVY', heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    for name in COMMANDS:
        assert name in out
    assert "HEAVY []" in out


def test_unknown_command_is_a_usage_error():
    res = CliRunner().invoke(cli, ["frobnicate"])
    assert res.exit_code == 2
