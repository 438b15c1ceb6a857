"""Open-loop replay: a simulated DIARC log gives back its commands and the same estimate."""

import dataclasses

import numpy as np
import pytest

from hydrolog.errors import ControlError, LogReadError
from hydrolog.estimation import estimate_log
from hydrolog.io import Log, read_log, write_log
from hydrolog.replay import command_difference, replay_log
from hydrolog.sim import load_scenario, simulate


@pytest.fixture(scope="module")
def diarc_log():
    # non-ideal plant (noise, quantisation, the lab's perturbed rig), with dropouts and jitter
    sc = dataclasses.replace(load_scenario("paper_p2p"), dropout_rate=0.03, time_jitter=0.002)
    return simulate(sc, controller="diarc", load_mass=5.0, duration=3.0, seed=3)


@pytest.mark.parametrize("suffix", [".csv", ".mcap"])
def test_replay_of_a_diarc_log_gives_back_its_commands_and_estimate(rig, diarc_log, tmp_path, suffix):
    assert np.isnan(diarc_log.frame["q1"]).any()  # the dropouts are in the log
    path = write_log(diarc_log, tmp_path / f"run{suffix}")
    log = read_log(path)
    r = replay_log(log, rig, controller="diarc")
    u = log.block("u")
    np.testing.assert_allclose(r.ucmd, u, rtol=0, atol=1e-9)
    assert max(r.stats["command"]["max_diff_v"]) <= 1e-9
    # DIARC's own estimator is the one estimate_log runs: same trace
    e = estimate_log(log, rig)
    np.testing.assert_allclose(r.trace.frame["m_hat"], e.m_hat, rtol=0, atol=1e-9)
    np.testing.assert_allclose(r.trace.frame["theta_m_t"], e.theta[:, 0], rtol=0, atol=1e-9)
    assert r.trace.meta.extra["kind"] == "trace"
    for c in ["ucmd1", "ucmd4", "m_hat", "m_lo", "m_hi", "theta_Fv_2", "excitation", "q1", "u1", "m_true"]:
        assert c in r.trace.frame.columns


def test_trace_survives_a_round_trip(rig, diarc_log, tmp_path):
    r = replay_log(diarc_log, rig, controller="diarc")
    back = read_log(write_log(r.trace, tmp_path / "trace.csv"))
    np.testing.assert_array_equal(back.frame["ucmd2"].to_numpy(), r.ucmd[:, 1])
    np.testing.assert_array_equal(back.frame["m_hat"].to_numpy(), r.trace.frame["m_hat"].to_numpy())


def test_replay_figures(rig, diarc_log):
    r = replay_log(diarc_log, rig, controller="diarc-noload")
    tab = r.to_frame()
    assert list(tab.columns) == ["joint", "max_error_deg", "rmse_deg", "iae_deg_s",
                                 "ucmd_max_diff_v", "ucmd_rms_diff_v"]
    # another controller commands something else than what was recorded
    assert tab.ucmd_max_diff_v.max() > 1e-3
    q, qref = diarc_log.block("q"), diarc_log.block("qref")
    ok = np.isfinite(q[:, 1])
    np.testing.assert_allclose(tab.max_error_deg[1], np.degrees(np.abs(q[ok, 1] - qref[ok, 1]).max()))
    est = r.stats["estimate"]
    assert {"mass_kg", "ci95_kg", "converged_at_s", "segments", "events"} <= set(est)


def test_replay_pid_uses_a_separate_estimator(rig):
    log = simulate("paper_p2p", controller="pid", load_mass=2.5, duration=2.0, seed=1)
    r = replay_log(log, rig, controller="pid")
    np.testing.assert_allclose(r.ucmd, log.block("u"), rtol=0, atol=1e-9)
    e = estimate_log(log, rig)
    np.testing.assert_allclose(r.trace.frame["m_hat"], e.m_hat, rtol=0, atol=1e-9)


def test_command_difference():
    d = command_difference(np.array([[1.0, 2.0], [3.0, np.nan]]), np.array([[0.5, 2.0], [3.0, 1.0]]))
    np.testing.assert_allclose(d["max_diff_v"], [0.5, 0.0])
    np.testing.assert_allclose(d["rms_diff_v"], [np.sqrt(0.125), 0.0])


def test_missing_channels_and_unknown_controller(rig, diarc_log):
    no_p = Log(diarc_log.frame.drop(columns=["pa2", "pb3"]), diarc_log.meta)
    with pytest.raises(LogReadError, match=r"missing channels pa2, pb3 needed for replaying controller 'diarc'"):
        replay_log(no_p, rig, controller="diarc")
    no_ref = Log(diarc_log.frame.drop(columns=["qref1"]), diarc_log.meta)
    with pytest.raises(LogReadError, match=r"missing channels qref1"):
        replay_log(no_ref, rig, controller="pid")
    with pytest.raises(ControlError, match=r"unknown controller 'lqr'"):
        replay_log(diarc_log, rig, controller="lqr")


def test_replay_of_a_derived_set_with_the_valve_lag_compensation_gives_back_its_commands():
    from hydrolog.rig import load_rig

    bench = load_rig("bench4dof")  # no hand-tuned set: derived, valve_lead = 3
    sc = dataclasses.replace(load_scenario("paper_p2p"), dropout_rate=0.03)
    log = simulate(sc, rig=bench, controller="diarc", load_mass=5.0, duration=3.0, seed=3)
    assert np.isnan(log.frame["q1"]).any()  # held samples, through which the spool model follows
    r = replay_log(log, bench, controller="diarc")
    np.testing.assert_allclose(r.ucmd, log.block("u"), rtol=0, atol=1e-9)
    # and the compensation was on in that run
    from hydrolog.control.diarc import make_diarc

    assert make_diarc(bench).valve_lag is not None
