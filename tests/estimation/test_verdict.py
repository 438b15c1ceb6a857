"""The verdict on an estimate: no false alarm on logs the rig file describes; a wrong rig file,
a broken log or an unusable one never gives a confident figure (docs/verdicts.md)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from hydrolog.cli.main import cli
from hydrolog.estimation import estimate_log
from hydrolog.estimation.calibrate import calibrate
from hydrolog.io import read_log, write_log
from hydrolog.io.log import Log
from hydrolog.rig import load_rig

REPO = Path(__file__).resolve().parents[2]
SAMPLES = REPO / "sample_logs"
ARM2 = REPO / "tests" / "data" / "arm2.toml"


@pytest.fixture(scope="module")
def arm2():
    return load_rig(ARM2)


@pytest.fixture(scope="module")
def arm2_logs(arm2, tmp_path_factory):
    """Simulated runs of the second arm (its own physical rig, noise, Stribeck friction):
    empty and 8 kg, as CSV and MCAP."""
    from hydrolog.sim import simulate

    d = tmp_path_factory.mktemp("arm2")
    out = {}
    for mass, suffix in ((0.0, ".mcap"), (8.0, ".csv")):
        p = d / f"arm2_{mass:g}{suffix}"
        write_log(simulate("paper_p2p", rig=arm2, load_mass=mass, duration=20.0, seed=5), p)
        out[mass] = p
    return out


@pytest.fixture(scope="module")
def calibrated(rig):
    rig_out, rep = calibrate(read_log(SAMPLES / "p2p_empty.mcap"), rig)
    assert rep["model_fit"]["fits"]
    return rig_out


def _estimate(*args):
    return CliRunner().invoke(cli, ["estimate", *map(str, args)])


@pytest.mark.parametrize("name", ["p2p_5kg.csv", "load_steps.mcap"])
def test_sample_logs_with_a_calibrated_rig_file_are_ok(calibrated, name):
    res = estimate_log(read_log(SAMPLES / name), calibrated)
    assert res.stats["verdict"] == "ok", res.stats["warnings"]
    assert res.stats["ci95_tolerance_kg"] == 0.0  # a calibrated file: as tight as before


def test_the_nominal_interval_holds_the_truth_on_the_readme_sample(rig):
    res = estimate_log(read_log(SAMPLES / "p2p_5kg.csv"), rig)
    lo, hi = res.stats["ci95_kg"]
    assert lo <= 5.0 <= hi and res.stats["ci95_tolerance_kg"] > 0
    assert res.stats["verdict"] == "ok", res.stats["warnings"]


@pytest.mark.parametrize("mass", [0.0, 8.0])
def test_a_second_arm_with_its_own_rig_file_is_ok_and_with_the_lab_one_doubtful(arm2, arm2_logs, rig, mass):
    log = read_log(arm2_logs[mass])
    own = estimate_log(log, arm2)
    assert own.stats["verdict"] == "ok", own.stats["warnings"]
    lo, hi = own.stats["ci95_kg"]
    assert lo <= mass <= hi
    wrong = estimate_log(log, rig)
    assert wrong.stats["verdict"] == "doubtful"
    fit = wrong.stats["model_fit"]
    assert not fit["fits"]
    msg = next(w for w in wrong.stats["warnings"] if "does not describe" in w)
    assert f"joint {rig.joints[fit['worst_joint'] - 1].name}'s torque residual" in msg
    assert any("the supply reads" in w for w in wrong.stats["warnings"])  # 140 bar against 80


def test_the_lab_sample_with_the_second_arms_rig_file_is_doubtful(arm2):
    res = estimate_log(read_log(SAMPLES / "p2p_5kg.csv"), arm2)
    assert res.stats["verdict"] == "doubtful" and not res.stats["model_fit"]["fits"]


def test_calibrate_refuses_a_log_its_rig_file_cannot_explain(tmp_path, arm2_logs):
    out = tmp_path / "cal.toml"
    for log_file, rig_file in ((arm2_logs[0.0], "lab4dof"), (SAMPLES / "p2p_empty.mcap", ARM2)):
        r = CliRunner().invoke(cli, ["calibrate", str(log_file), "--rig", str(rig_file), "-o", str(out)])
        assert r.exit_code == 1 and "cannot explain" in r.output and "N m RMS" in r.output, r.output
        assert not out.exists()
    r = CliRunner().invoke(cli, ["calibrate", str(arm2_logs[0.0]), "-o", str(out), "--force"])
    assert r.exit_code == 0, r.output
    text = out.read_text()
    assert "# WARNING (written with --force)" in text and "cannot explain" in text
    load_rig(out)


def test_calibrate_marks_what_the_log_determined(tmp_path, arm2_logs):
    out = tmp_path / "cal.toml"
    r = CliRunner().invoke(cli, ["calibrate", str(arm2_logs[0.0]), "--rig", str(ARM2), "-o", str(out), "--json"])
    assert r.exit_code == 0, r.output
    rep = json.loads(r.stdout)
    text = out.read_text()
    assert "WARNING" not in text
    for nm, st in rep["status"].items():
        assert st in ("determined", "poorly_determined", "at_bound", "kept")
    assert text.count("# determined by the log") == sum(st == "determined" for st in rep["status"].values())
    assert text.count("# NOT identified: the starting rig file's value") == 4  # the offsets
    assert load_rig(out).calibration


def test_time_going_back_in_memory_invents_no_load_change(rig):
    log = read_log(SAMPLES / "p2p_5kg.csv")
    fr = log.frame.copy()
    k = len(fr) // 2
    fr.loc[k:, "t"] -= 10.0
    res = estimate_log(Log(fr, log.meta), rig)
    assert res.events == [] and res.stats["verdict"] == "doubtful"
    assert any("time goes back 1 time(s)" in w for w in res.stats["warnings"])
    assert res.stats["rejected_samples"] >= 400


def test_time_going_back_in_a_file_invents_no_load_change(tmp_path, rig):
    log = read_log(SAMPLES / "load_steps.mcap")
    fr = log.frame.copy()
    k = int(np.searchsorted(fr["t"], 20.0))  # the clock goes back 5 s inside the 2.5 kg stretch (12.9-29.1 s)
    fr.loc[k:, "t"] -= 5.0
    p = tmp_path / "back.csv"
    write_log(Log(fr.drop(columns=["m_true"]), log.meta), p)
    res = estimate_log(read_log(p), rig)
    times = [e["t"] for e in res.events]
    # the true changes (29.1 and 45.4 s, 5 s earlier past the break) are found; nothing at the break
    assert not any(abs(t - 20.0) < 3.0 for t in times), times
    assert any(24.1 <= t <= 25.5 for t in times) and any(40.4 <= t <= 41.8 for t in times), times
    assert res.stats["verdict"] == "doubtful"


def test_every_sample_rejected_is_an_error(tmp_path):
    log = read_log(SAMPLES / "p2p_5kg.csv")
    nan = log.frame.copy()
    nan[[f"pa{i}" for i in range(1, 5)]] = np.nan
    a = tmp_path / "no_pressure.csv"
    write_log(Log(nan, log.meta), a)
    short = tmp_path / "short.mcap"
    write_log(Log(read_log(SAMPLES / "p2p_empty.mcap").frame.iloc[:6].reset_index(drop=True)), short)
    for p in (a, short):
        r = _estimate(p)
        assert r.exit_code == 1 and r.stderr.startswith("Error: ") and "learnt from none" in r.stderr, r.output
        assert "Traceback" not in r.output
        r = _estimate(p, "--json")
        d = json.loads(r.stdout)
        assert r.exit_code == 1 and d["verdict"] == "unusable"
        # no figure, and nothing claims to have converged
        assert d["mass_kg"] is None and d["converged_at_s"] is None and d["updates"] == 0
        assert all(s["mass_kg"] is None and not s["settled"] for s in d["segments"])


def test_doubtful_warns_on_stderr_and_strict_fails(tmp_path, arm2):
    r = _estimate(SAMPLES / "p2p_5kg.csv", "--rig", ARM2, "--json")
    assert r.exit_code == 0
    d = json.loads(r.stdout)
    assert d["verdict"] == "doubtful"
    assert [ln for ln in r.stderr.splitlines() if ln.startswith("Warning: ")] == [f"Warning: {w}" for w in d["warnings"]]
    r = _estimate(SAMPLES / "p2p_5kg.csv", "--rig", ARM2, "--strict")
    assert r.exit_code == 1 and "Error: " in r.stderr and "--strict" in r.stderr
    r = _estimate(SAMPLES / "p2p_5kg.csv", "--strict")
    assert r.exit_code == 0 and "verdict: ok" in r.stdout and not r.stderr


def test_a_wrong_unit_is_an_error_naming_the_map_unit(tmp_path):
    log = read_log(SAMPLES / "p2p_5kg.csv")
    fr = log.frame.copy()
    for c in fr.columns:
        if c[:2] in ("pa", "pb") or c == "ps":
            fr[c] = fr[c] / 1e5
    p = tmp_path / "bar.csv"
    write_log(Log(fr, log.meta), p)
    r = _estimate(p)
    assert r.exit_code == 1 and 'unit = "bar"' in r.stderr and r.stdout == ""
    r = CliRunner().invoke(cli, ["inspect", str(p)])
    assert r.exit_code == 0 and 'unit = "bar"' in r.output and "not usable for estimation" in r.output


def test_calibrate_refuses_a_log_in_the_wrong_unit(tmp_path):
    log = read_log(SAMPLES / "p2p_empty.mcap")
    fr = log.frame.copy()
    fr["t"] = fr["t"] * 1000.0  # a clock in ms
    p = tmp_path / "ms.csv"
    write_log(Log(fr, log.meta), p)
    out = tmp_path / "cal.toml"
    r = CliRunner().invoke(cli, ["calibrate", str(p), "-o", str(out)])
    assert r.exit_code == 1 and 'unit = "ms"' in r.output and not out.exists(), r.output


def test_tolerances_add_to_the_allowance(rig):
    """The fixed parameters' tolerance term (tolerance_sq) widens every joint's allowance;
    mu's mean square or the angles give the same allowance."""
    import hydrolog.estimation.verdict as verdict
    from hydrolog.estimation import PayloadEstimator

    est = PayloadEstimator(rig)
    rng = np.random.default_rng(3)
    Phi = rng.normal(size=(250, 4, 17))
    q = rng.uniform(-0.5, 0.5, (250, 4))
    sq = verdict.tolerance_sq(est, Phi)
    np.testing.assert_allclose(sq, np.sum((Phi[:, :, est.X] * est.tol_X) ** 2, -1), rtol=1e-15)
    mu_ms = np.mean(est.acts.mu(q) ** 2, axis=0)
    plain = verdict.fit_allowance(est, q)
    np.testing.assert_array_equal(verdict.fit_allowance(est, mu_ms=mu_ms), plain)
    assert (verdict.fit_allowance(est, q, tol_ms=sq.mean(0)) > plain).all()


def test_an_estimate_on_the_payload_bound_is_doubtful(rig):
    """5 kg estimated with a rig file whose payload_max is 2 kg: eq. 36 clips the estimate at 2 kg,
    which must not read as a 2 kg payload."""
    log = read_log(SAMPLES / "p2p_5kg.csv")
    res = estimate_log(log, dataclasses.replace(rig, payload_max=2.0))
    assert res.stats["mass_kg"] == pytest.approx(2.0) and res.stats["payload_max_kg"] == 2.0
    found = {f["check"]: f for f in res.stats["findings"]}
    assert found["payload_bound"]["level"] == "doubtful" and res.stats["verdict"] != "ok"
    assert "upper bound, 2 kg" in found["payload_bound"]["message"]
    assert "payload_bound" not in {f["check"] for f in estimate_log(log, rig).stats["findings"]}
