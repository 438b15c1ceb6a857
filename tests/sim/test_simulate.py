"""simulate(): closed loop, the log it writes, determinism, seeds, dropouts, the PID acceptance."""

import numpy as np
import pandas as pd
import pytest

from hydrolog.control.pid import make_pid
from hydrolog.errors import ConfigError
from hydrolog.io import read_log, write_log
from hydrolog.io.registry import WRITERS
from hydrolog.sim import LAB_RIG_SEED, simulate
from hydrolog.sim.scenario import load_scenario
from hydrolog.step import Sample

COLUMNS = (["t"] + [f"q{i}" for i in range(1, 5)] + [f"pa{i}" for i in range(1, 5)]
           + [f"pb{i}" for i in range(1, 5)] + ["ps"] + [f"u{i}" for i in range(1, 5)]
           + [f"qref{i}" for i in range(1, 5)] + ["m_true"])


@pytest.fixture(scope="module")
def p2p_5kg():
    """20 s of paper_p2p with 5 kg and the retuned PID on the lab's rig (noise seed 1)."""
    return simulate("paper_p2p", load_mass=5.0, duration=20.0, seed=1)


def test_log_has_the_canonical_columns_and_meta(p2p_5kg):
    log = p2p_5kg
    assert set(COLUMNS) <= set(log.frame.columns)
    assert len(log) == 801 and log.meta.sample_period == 0.025
    np.testing.assert_allclose(np.diff(log.t), 0.025, atol=1e-12)
    x = log.meta.extra
    assert x["scenario"] == "paper_p2p" and x["controller"] == "pid" and x["seed"] == 1
    assert x["rig_seed"] == LAB_RIG_SEED and x["ideal"] is False
    assert log.meta.rig == "lab4dof"
    np.testing.assert_array_equal(log.frame["m_true"], 5.0)


def test_pid_follows_paper_p2p_without_stops_saturation_or_pump_overdemand(rig, p2p_5kg):
    from hydrolog.metrics.tracking import log_tracking

    d = p2p_5kg.meta.extra["plant"]
    assert max(d["end_stop_time_s"]) == 0.0 and min(d["min_stop_margin_m"]) > 0.01
    assert max(d["longest_saturation_s"]) < 0.25 and max(d["saturation_fraction"]) < 0.01
    assert d["pump_demand_ratio"] < 1.0 and d["over_demand_time_s"] == 0.0
    assert d["pump_limited_time_s"] == 0.0 and d["min_supply_pressure_pa"] > rig.hydraulics.supply_pressure
    s = log_tracking(p2p_5kg, rig).stats
    for i in range(1, 5):
        assert s[f"max_error_deg_j{i}"] < 0.5
        assert s[f"rmse_deg_j{i}"] < 0.2


def test_the_log_holds_exactly_the_samples_the_controller_saw(rig, p2p_5kg):
    """Replaying the PID over the logged samples gives back the logged commands."""
    log = p2p_5kg
    pid = make_pid(rig)
    q, pa, pb, qref, u = (log.block(k) for k in ("q", "pa", "pb", "qref", "u"))
    ps = log.frame["ps"].to_numpy()
    out = np.array([pid.step(Sample(t, q[k], pa[k], pb[k], qref[k], ps[k])) for k, t in enumerate(log.t)])
    np.testing.assert_allclose(out, u, atol=1e-12, rtol=0)


@pytest.mark.parametrize("suffix", sorted({".csv", ".mcap"} & {f".{k}" for k in WRITERS}))
def test_simulate_write_read_gives_the_same_table(tmp_path, p2p_5kg, suffix):
    log = p2p_5kg
    path = write_log(log, tmp_path / f"run{suffix}")
    back = read_log(path)
    pd.testing.assert_frame_equal(back.frame[COLUMNS], log.frame[COLUMNS], check_exact=True)
    assert back.meta.rig == "lab4dof"


def test_runs_are_deterministic_and_seeds_do_what_they_say():
    a = simulate("paper_p2p", load_mass=2.0, duration=2.0, seed=3)
    b = simulate("paper_p2p", load_mass=2.0, duration=2.0, seed=3)
    pd.testing.assert_frame_equal(a.frame, b.frame, check_exact=True)
    c = simulate("paper_p2p", load_mass=2.0, duration=2.0, seed=4)
    assert not np.array_equal(a.block("pa"), c.block("pa"))  # another noise draw
    lab = simulate("paper_p2p", load_mass=2.0, duration=2.0, seed=3, rig_seed=LAB_RIG_SEED)
    pd.testing.assert_frame_equal(a.frame, lab.frame, check_exact=True)  # default = the lab's rig
    other = simulate("paper_p2p", load_mass=2.0, duration=2.0, seed=3, rig_seed=99)
    assert not np.array_equal(a.block("q"), other.block("q"))  # another machine


def test_ideal_run_is_noise_free_and_unquantized():
    log = simulate("paper_p2p", load_mass=2.0, duration=2.0, ideal=True)
    q = log.block("q")[log.t > 1.2]  # moving (the first second is a dwell at the start pose)
    lsb = 2 * np.pi / 2**14
    assert np.mean(np.abs(q / lsb - np.round(q / lsb)) > 1e-6) > 0.95
    assert log.meta.extra["ideal"] is True and log.meta.extra["rig_seed"] is None
    # at rest at the start: the exact pressures, no noise
    np.testing.assert_array_equal(log.frame.loc[0, ["q1", "q2", "q3", "q4"]].to_numpy(), log.block("qref")[0])


def test_load_schedule_drives_m_true_and_overrides_load_mass():
    log = simulate("load_steps", duration=3.0, load_schedule="0:0,1:2.5,2:5")
    m = log.frame["m_true"].to_numpy()
    t = log.t
    np.testing.assert_array_equal(m[t < 1], 0.0)
    np.testing.assert_array_equal(m[(t >= 1) & (t < 2)], 2.5)
    np.testing.assert_array_equal(m[t >= 2], 5.0)
    const = simulate("load_steps", duration=1.0, load_mass=7.5)
    np.testing.assert_array_equal(const.frame["m_true"], 7.5)


def test_dropouts_and_jitter(tmp_path):
    sc = load_scenario("paper_p2p")
    import dataclasses

    sc = dataclasses.replace(sc, dropout_rate=0.1, time_jitter=0.002)
    log = simulate(sc, load_mass=1.0, duration=5.0, seed=5)
    bad = log.frame["q1"].isna().to_numpy()
    assert 5 < bad.sum() < 40 and log.meta.extra["plant"]["dropouts"] == bad.sum()
    assert np.all(log.frame.loc[bad, ["pa1", "pb4", "ps"]].isna())
    assert np.all(np.isfinite(log.block("u")))  # the PID held its command through them
    dt = np.diff(log.t)
    assert np.all(dt > 0) and np.std(dt) > 1e-4  # jittered but increasing


def test_bad_arguments_raise_config_errors():
    with pytest.raises(ConfigError, match="--load-mass"):
        simulate("paper_p2p", load_mass=-1.0, duration=1.0)
    with pytest.raises(ConfigError, match="--duration"):
        simulate("paper_p2p", duration=0.0)
    with pytest.raises(ConfigError, match="1 ms"):
        simulate("paper_p2p", duration=1.0, dt=5e-3)


def test_paper_sim_carries_the_sphere():
    log = simulate("paper_sim", duration=1.0)
    assert log.meta.extra["payload_radius"] == 0.04
    np.testing.assert_array_equal(log.frame["m_true"], 10.0)
