"""``hydrolog replay`` on the command line."""

import json

import pandas as pd
import pytest
from click.testing import CliRunner

from hydrolog.cli.main import cli
from hydrolog.io import write_log
from hydrolog.sim import simulate


@pytest.fixture(scope="module")
def log_path(tmp_path_factory):
    p = tmp_path_factory.mktemp("replay") / "run.csv"
    write_log(simulate("paper_p2p", controller="diarc", load_mass=5.0, duration=2.0, seed=2), p)
    return p


def test_replay_text_and_trace(log_path, tmp_path):
    out = tmp_path / "trace.csv"
    r = CliRunner().invoke(cli, ["replay", str(log_path), "--controller", "diarc", "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert "ucmd - u: max 0 V" in r.output
    assert "payload estimate" in r.output and "load point" in r.output
    assert {"ucmd1", "m_hat", "theta_m_t"} <= set(pd.read_csv(out).columns)


def test_replay_json(log_path):
    r = CliRunner().invoke(cli, ["replay", str(log_path), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert d["controller"] == "diarc"
    assert max(d["command"]["max_diff_v"]) <= 1e-9
    assert len(d["tracking"]["per_joint"]["max_error_deg"]) == 4
    assert d["estimate"]["mass_kg"] > 0


def test_replay_unknown_controller(log_path):
    r = CliRunner().invoke(cli, ["replay", str(log_path), "--controller", "lqr"])
    assert r.exit_code == 2  # a usage error: --controller is a choice (cli/options.py)
    assert "Invalid value for '--controller': 'lqr' is not one of 'pid', 'diarc', 'diarc-noload'" in r.output


def test_replay_missing_channels(log_path, tmp_path):
    p = tmp_path / "nopressure.csv"
    pd.read_csv(log_path).drop(columns=["pa1", "pb1"]).to_csv(p, index=False)
    r = CliRunner().invoke(cli, ["replay", str(p)])
    assert r.exit_code == 1
    lines = r.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error: ")
    assert "missing channels pa1, pb1" in lines[0]


def test_replay_help():
    r = CliRunner().invoke(cli, ["replay", "--help"])
    assert r.exit_code == 0
    assert "--controller" in r.output and "--json" in r.output and "--map" in r.output
