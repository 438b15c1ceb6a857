"""`hydrolog estimate`: summary, JSON keys, trace output, missing channels, gaps."""

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "estimation"))
from synth import synth_log  # noqa: E402

from hydrolog.cli.main import cli  # noqa: E402
from hydrolog.io import read_log, write_log  # noqa: E402
from hydrolog.io.log import Log  # noqa: E402

KEYS = {"mass_kg", "ci95_kg", "converged_at_s", "segments", "events", "excitation", "samples_per_s",
        "skipped_samples"}


@pytest.fixture(scope="module")
def p2p_log(tmp_path_factory, rig):
    p = tmp_path_factory.mktemp("est") / "run5.csv"
    write_log(synth_log(rig, 5.0, duration=15, seed=11), p)
    return p


def test_json_has_every_design_key_and_consistent_error(p2p_log):
    r = CliRunner().invoke(cli, ["estimate", str(p2p_log), "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.output)
    assert KEYS <= set(d)
    seg = d["segments"][0]
    for k in ("t_start_s", "t_end_s", "mass_kg", "ci95_kg", "convergence_s", "true_mass_kg", "error_pct"):
        assert k in seg
    assert seg["error_pct"] == pytest.approx((seg["mass_kg"] - seg["true_mass_kg"]) / seg["true_mass_kg"] * 100)
    assert d["ci95_kg"][0] <= d["mass_kg"] <= d["ci95_kg"][1]
    assert abs(d["mass_kg"] - 5.0) < 0.25


def test_human_summary_and_trace(p2p_log, tmp_path):
    out = tmp_path / "trace.csv"
    r = CliRunner().invoke(cli, ["estimate", str(p2p_log), "-o", str(out)])
    assert r.exit_code == 0, r.output
    assert "payload" in r.output and "true 5.000 kg" in r.output
    tr = read_log(out)
    assert {"m_hat", "m_lo", "m_hi", "theta_m_t", "excitation"} <= set(tr.frame.columns)
    assert tr.meta.extra["kind"] == "trace"


def test_missing_pressure_channels_fail_with_one_error_line(tmp_path, rig):
    log = synth_log(rig, 1.0, duration=2)
    p = tmp_path / "nopress.csv"
    write_log(Log(log.frame.drop(columns=["pa1", "pa2", "pa3", "pa4"]), log.meta), p)
    r = CliRunner().invoke(cli, ["estimate", str(p), "--json"])
    assert r.exit_code == 1
    assert "Error:" in r.output and "pa1, pa2, pa3, pa4" in r.output
    assert "Traceback" not in r.output


def test_gaps_are_reported_as_skipped(tmp_path, rig):
    log = synth_log(rig, 2.5, duration=10, seed=12)
    fr = log.frame.copy()
    fr.loc[100:119, "pb2"] = np.nan
    p = tmp_path / "gappy.csv"
    write_log(Log(fr, log.meta), p)
    r = CliRunner().invoke(cli, ["estimate", str(p), "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.output)["skipped_samples"] == 20
    r = CliRunner().invoke(cli, ["estimate", str(p)])
    assert "skipped 20 samples" in r.output


def test_help_and_a_bad_estimate_choice():
    r = CliRunner().invoke(cli, ["estimate", "--help"])
    assert r.exit_code == 0 and "--json" in r.output
    r = CliRunner().invoke(cli, ["estimate", "x.csv", "--estimate", "nonsense"])
    assert r.exit_code == 2


def test_trace_as_mcap_keeps_the_estimator_columns(p2p_log, tmp_path):
    out = tmp_path / "trace.mcap"
    r = CliRunner().invoke(cli, ["estimate", str(p2p_log), "-o", str(out), "--json"])
    assert r.exit_code == 0, r.output
    tr = read_log(out)
    d = json.loads(r.output)
    assert {"m_hat", "m_lo", "m_hi", "theta_Fc_2"} <= set(tr.frame.columns)
    assert tr.frame["m_hat"].to_numpy()[-1] == pytest.approx(d["mass_kg"], rel=1e-6)


def test_speed_of_the_whole_command_is_reported_apart_from_the_estimators(p2p_log):
    r = CliRunner().invoke(cli, ["estimate", str(p2p_log), "--json"])
    d = json.loads(r.output)
    cmd = d["command"]
    assert cmd["wall_s"] > 0
    # the command includes the estimator's own time, so it is never faster than the estimator
    assert cmd["log_seconds_per_s"] <= d["log_seconds_per_s"]
    text = CliRunner().invoke(cli, ["estimate", str(p2p_log)]).output
    assert "whole command (read, estimate, write)" in text and "estimator alone" in text
