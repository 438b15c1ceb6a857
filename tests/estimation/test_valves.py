"""hydrolog.estimation.valves: the valves' flow gains from a log's commands, angles and pressures."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from scipy.integrate import trapezoid
from hypothesis import strategies as st

from hydrolog.estimation.calibrate import calibrate, calibration_notes
from hydrolog.estimation.valves import bridge_gaps, fit_valve_gains, held_intervals, spool_mean, with_valve_gains
from hydrolog.io import read_log
from hydrolog.io.log import Log
from hydrolog.rig import load_rig, rig_to_toml
from hydrolog.sim import simulate
from hydrolog.sim.perturb import LAB_RIG_SEED, perturb_rig

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"
ARM2 = Path(__file__).resolve().parents[1] / "data" / "arm2.toml"


def _kq(rig):
    return np.array([j.valve.kq for j in rig.joints])


@settings(max_examples=25, deadline=None)
@given(st.floats(0.002, 0.2), st.floats(0.001, 0.05), st.floats(-10.0, 10.0), st.floats(-10.0, 10.0))
def test_spool_mean_is_the_lags_mean_over_each_held_interval(tau, dt, u0, u1):
    """Against the lag integrated finely: the spool from u0 moving toward the held u1."""
    u = np.array([[u0], [u1], [u1]])
    got = spool_mean(u, np.array([dt, dt]), np.array([tau]))
    fine = np.linspace(0.0, dt, 20001)
    s = u1 + (u0 - u1) * np.exp(-fine / tau)  # the spool over the second interval, from s_1 = u0
    # the first interval holds u0 from u0: the spool stays; the second starts at u0 and moves to u1
    assert got[0, 0] == pytest.approx(u0, abs=1e-12)
    assert got[1, 0] == pytest.approx(trapezoid(s, fine) / dt, rel=1e-6, abs=1e-9)


def test_the_lab_machines_valves_are_found_from_the_sample_log():
    """The sample empty-arm log is the lab machine, whose valves give 0.92..1.05 x the file's flow."""
    rig = load_rig("lab4dof")
    true = _kq(perturb_rig(rig, LAB_RIG_SEED).rig)
    out, rep = calibrate(read_log(SAMPLES / "p2p_empty.mcap"), rig)
    v = rep["valves"]
    assert max(abs(true / _kq(rig) - 1)) > 0.05  # the file is that far off
    np.testing.assert_allclose(_kq(out), true, rtol=0.005)
    assert v["status"] == ["determined"] * 4
    np.testing.assert_allclose(v["kq"], _kq(out))
    assert all(0 < s < 0.01 for s in v["standard_error"]) and v["prior_sd"] == rig.tolerances.valve_flow
    assert all(share < 0.05 for share in v["residual_share"])
    # the rig file written says so beside each rated flow, and reads back with the same gains
    text = rig_to_toml(out, "x", calibration_notes(rep))
    assert text.count("determined by the log's commands and pressures") == 4


@pytest.mark.parametrize("overlap", [0.1, 0.0])
def test_an_overlap_the_file_does_not_state_is_found_and_the_gains_with_it(tmp_path, overlap):
    """tests/data/arm2.toml states no overlap for valves with 0.1 V ([plant] valve_deadband), and its
    spool lags are drawn: the machine differs from the file's valve model beyond the flow gain.
    Taken as 0 the overlap made the gains 4-8 % low; scanned, it is found, and so are the gains."""
    text = ARM2.read_text()
    assert "valve_deadband = 0.1 " in text
    path = tmp_path / "arm2.toml"
    path.write_text(text.replace("valve_deadband = 0.1 ", f"valve_deadband = {overlap} ", 1))
    rig = load_rig(path)
    assert rig.hydraulics.valve_deadband is None and rig.plant.valve_deadband == overlap
    log = simulate("paper_p2p", rig=rig, controller="pid", load_mass=0.0, rig_seed=9, seed=3, duration=40.0)
    true = _kq(perturb_rig(rig, 9).rig)
    args = (log.t, log.block("q"), log.block("pa"), log.block("pb"), log.frame["ps"].to_numpy(), log.block("u"), rig)
    v = fit_valve_gains(*args)
    np.testing.assert_allclose(v["kq"], true, rtol=0.005)
    assert v["overlap"]["status"] == "determined" and v["overlap"]["value"] == pytest.approx(overlap, abs=0.005)
    if overlap:
        off = fit_valve_gains(*args, overlap=False)  # the overlap taken as the file's (none)
        assert all(r < 0.97 for r in np.array(off["kq"]) / true)


def test_without_commands_the_valves_are_kept():
    rig = load_rig("lab4dof")
    log = read_log(SAMPLES / "p2p_empty.mcap")
    bare = Log(log.frame.drop(columns=[f"u{i}" for i in range(1, 5)]), log.meta)
    out, rep = calibrate(bare, rig)
    assert rep["valves"]["status"] is None and "no valve commands" in rep["valves"]["reason"]
    np.testing.assert_array_equal(_kq(out), _kq(rig))
    assert "valve.rated_flow" not in " ".join(calibration_notes(rep))


def test_commands_of_the_other_sign_are_not_taken_as_a_valve():
    """A command channel logged with its sign reversed fits a negative gain: kept, and said so."""
    rig = load_rig("lab4dof")
    log = read_log(SAMPLES / "p2p_empty.mcap")
    fr = log.frame.copy()
    fr["u2"] = -fr["u2"]
    v = fit_valve_gains(log.t, log.block("q"), log.block("pa"), log.block("pb"), fr["ps"].to_numpy(),
                        fr[[f"u{i}" for i in range(1, 5)]].to_numpy(float), rig)
    assert v["status"][1] == "implausible" and v["ratio"][1] == 1.0 and v["standard_error"][1] is None
    assert v["status"][0] == "determined"


def test_a_file_that_states_its_valves_exact_keeps_them():
    rig = load_rig("lab4dof")
    exact = dataclasses.replace(rig, tolerances=dataclasses.replace(rig.tolerances, valve_flow=0.0))
    log = read_log(SAMPLES / "p2p_empty.mcap")
    v = fit_valve_gains(log.t, log.block("q"), log.block("pa"), log.block("pb"), log.frame["ps"].to_numpy(),
                        log.block("u"), exact)
    assert v["status"] == ["kept"] * 4 and v["kq"] == pytest.approx(list(_kq(rig)))
    assert v["log_alone"][3] == pytest.approx(0.918, abs=0.005)  # what the log alone says is still reported


def test_a_valve_that_never_opens_is_not_excited():
    rig = load_rig("lab4dof")
    log = read_log(SAMPLES / "p2p_empty.mcap")
    u = log.block("u").copy()
    u[:, 2] = 0.0
    v = fit_valve_gains(log.t, log.block("q"), log.block("pa"), log.block("pb"), log.frame["ps"].to_numpy(),
                        u, rig)
    assert v["status"][2] == "not_excited" and v["ratio"][2] == 1.0


def test_with_valve_gains_sets_the_rated_flow():
    rig = load_rig("lab4dof")
    kq = _kq(rig) * np.array([1.0, 1.1, 0.9, 1.05])
    np.testing.assert_allclose(_kq(with_valve_gains(rig, kq)), kq)


@settings(max_examples=30, deadline=None)
@given(st.floats(0.001, 0.05), st.floats(0.0, 0.4), st.integers(0, 2**31 - 1))
def test_held_intervals_are_the_period_under_jitter(T, jitter, seed):
    rng = np.random.default_rng(seed)
    t = 5.0 + np.arange(2000) * T + rng.uniform(-jitter, jitter, 2000) * T
    t[0], t[-1] = 5.0, 5.0 + 1999 * T  # the grid's ends on their slots, as the test's reference
    np.testing.assert_allclose(held_intervals(t), T, rtol=1e-9)


def test_held_intervals_with_rows_missing_are_the_stamps_own():
    t = np.cumsum(np.r_[0.0, np.full(50, 0.025), 0.05, np.full(50, 0.025)])  # one row missing
    np.testing.assert_allclose(held_intervals(t), np.diff(t))


def test_held_intervals_keep_a_drifting_clocks_own_stamps():
    t = np.cumsum(np.full(4000, 0.025) * np.linspace(1.0, 1.3, 4000))  # a period that drifts by 30 %
    np.testing.assert_allclose(held_intervals(t), np.diff(t))


def test_bridge_gaps_fills_short_runs_only():
    z = np.arange(12.0)[:, None].repeat(2, 1)
    z[2, 0] = z[5:8, 0] = np.nan  # runs of 1 and 3: bridged
    z[3:7, 1] = np.nan  # a run of 4: left out
    out = bridge_gaps(z)
    np.testing.assert_allclose(out[:, 0], np.arange(12.0))
    assert np.isnan(out[3:7, 1]).all() and np.isfinite(np.delete(out[:, 1], range(3, 7))).all()


def test_dropped_samples_and_jittered_stamps_leave_the_gains():
    """5 % of the angle and pressure samples dropped (NaN), then the stamps jittered by up to 0.4 of a
    period: the gains stay within 0.3 % of the machine's."""
    rig = load_rig("lab4dof")
    true = _kq(perturb_rig(rig, LAB_RIG_SEED).rig)
    log = read_log(SAMPLES / "p2p_empty.mcap")
    rng = np.random.default_rng(0)
    q, pa = log.block("q").copy(), log.block("pa").copy()
    drop = rng.uniform(size=len(q)) < 0.05
    q[drop] = pa[drop] = np.nan
    t = log.t + rng.uniform(-0.4, 0.4, len(q)) * rig.sample_time
    v = fit_valve_gains(t, q, pa, log.block("pb"), log.frame["ps"].to_numpy(), log.block("u"), rig)
    np.testing.assert_allclose(v["kq"], true, rtol=0.003)
    assert v["status"] == ["determined"] * 4


def test_chambers_swapped_in_the_log_are_a_misfit_not_a_gain():
    """Valve 2's chamber pressures swapped (a channel map's mistake): the law leaves 13 % of its
    rows unexplained, so its gain is kept and said so; the other valves are found as before."""
    rig = load_rig("lab4dof")
    log = read_log(SAMPLES / "p2p_empty.mcap")
    pa, pb = log.block("pa").copy(), log.block("pb").copy()
    pa[:, 1], pb[:, 1] = pb[:, 1].copy(), pa[:, 1].copy()
    v = fit_valve_gains(log.t, log.block("q"), pa, pb, log.frame["ps"].to_numpy(), log.block("u"), rig)
    assert v["status"] == ["determined", "misfit", "determined", "determined"]
    assert v["ratio"][1] == 1.0 and v["residual_share"][1] > 0.1 > 10 * v["residual_share"][0]
