"""Gains from the rig file (hydrolog.control.tuning, docs/tuning.md) and which set a rig gets."""

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose

from hydrolog.control.diarc import load_diarc_config, make_diarc
from hydrolog.control.gains import GAIN_NAMES, DiarcGains
from hydrolog.control.pid import load_pid_gains, make_pid
from hydrolog.control.tuning import (C_SAMPLE, N_HYDRAULIC, N_LEAD, N_TRACKER, N_VALVE, TRACKER_PER_SAMPLE, derive_diarc,
                                    derive_pid, scan_joints)
from hydrolog.recipes import RECIPES
from hydrolog.rig import load_rig

RIGS = sorted(p.stem for p in (RECIPES / "rigs").glob("*.toml"))


@pytest.mark.parametrize("name", RIGS)
def test_derived_gains_obey_the_separation_rule(name):
    rig = load_rig(name)
    g = derive_diarc(rig)
    s = scan_joints(rig)
    for key in GAIN_NAMES + ("d1_max", "d2_max"):
        v = np.array(getattr(g.gains if key in GAIN_NAMES else g, key))
        assert v.shape == (4,) and np.all(np.isfinite(v)) and np.all(v > 0), key
        assert len(g.why[key]) == 4
    k1 = np.array(g.gains.k1)
    tol = 1 + 5e-3  # 3 significant digits
    assert np.all(k1 * rig.sample_time <= C_SAMPLE * tol)
    # the valve as the loops see it through the valve-lag compensation (control/valve_lag.py)
    w_v = N_LEAD * s.omega_v
    assert g.valve_lead == N_LEAD
    assert np.all(k1 <= s.omega_h_min / N_HYDRAULIC * tol) and np.all(k1 <= w_v / N_VALVE * tol)
    # force loop at most the sampling rate and the valve's bandwidth (k3 / beta_min_ratio)
    assert np.all(np.array(g.gains.k3) / 0.7 <= np.minimum(1 / rig.sample_time, w_v) * tol)
    assert np.all(s.M_min <= s.M_max) and np.all(s.omega_h_min <= s.omega_h_max)
    p = derive_pid(rig)
    assert np.all(np.array(p.gains.kp) > 0) and np.all(np.array(p.gains.kff) > 0)


def test_a_faster_sample_time_and_a_heavier_arm_move_the_gains_the_right_way():
    rig = load_rig("lab4dof")
    slow = derive_diarc(rig.replace(sample_time=0.05))
    base = derive_diarc(rig)
    assert np.all(np.array(slow.gains.k1) <= np.array(base.gains.k1))
    heavy = rig.replace(payload_max=2 * rig.payload_max)
    h = derive_diarc(heavy)
    assert np.all(np.array(h.gains.k2) >= np.array(base.gains.k2))  # k2 scales with the heaviest inertia
    assert h.gains.k1[0] <= base.gains.k1[0]  # joint 1's oil column against a heavier payload: a lower omega_h


def test_the_velocity_tracker_follows_the_sampling_but_stays_within_a_few_velocity_loops(monkeypatch):
    rig = load_rig("lab4dof")
    g = derive_diarc(rig)  # 25 ms: the sampling sets it (the lab set's 25 rad/s)
    assert g.velocity_bandwidth == pytest.approx(TRACKER_PER_SAMPLE / rig.sample_time)
    fast = rig.replace(sample_time=0.001)  # a 1 kHz target: 0.625 / Ts = 625 rad/s, a decade above every loop
    f = derive_diarc(fast)
    w2 = 2 * np.array(f.gains.k1)
    assert f.velocity_bandwidth == pytest.approx(N_TRACKER * w2.max(), rel=5e-3)
    assert f.velocity_bandwidth < TRACKER_PER_SAMPLE / fast.sample_time
    assert "3 max omega_2" in f.why["velocity_bandwidth"]
    # the slower tracker passes less of each pose's resonance, so k2's cap is higher than with the
    # tracker at 0.625 / Ts (what the rule gave before the velocity loops bounded it)
    monkeypatch.setattr("hydrolog.control.tuning.N_TRACKER", 1e9)
    per_sample = derive_diarc(fast)
    assert per_sample.velocity_bandwidth == pytest.approx(625.0)
    assert np.all(np.array(f.gains.k2) >= np.array(per_sample.gains.k2))
    assert np.any(np.array(f.gains.k2) > 1.5 * np.array(per_sample.gains.k2))


def test_the_lab_rig_keeps_its_hand_tuned_set_and_others_get_derived_gains():
    lab = load_rig("lab4dof")
    cfg = load_diarc_config()
    assert cfg.rig == "lab4dof"
    c = make_diarc(lab, use_estimator=False).config
    assert c.gain_set == "retuned" and c.gains == dict(cfg.sets)["retuned"]
    other = lab.replace(name="some_other_arm")
    c = make_diarc(other, use_estimator=False).config
    g = derive_diarc(other)
    assert c.gain_set == "derived" and isinstance(c.gains, DiarcGains) and c.gains == g.gains
    assert c.d1_max == g.d1_max and c.d2_max == g.d2_max
    # asked for by name, either set on either rig
    assert make_diarc(lab, gains="derived", use_estimator=False).config.gains == derive_diarc(lab).gains
    assert make_diarc(other, gains="retuned", use_estimator=False).config.gains == dict(cfg.sets)["retuned"]
    # a file that names no rig is used as it stands everywhere
    anywhere = dataclasses.replace(cfg, rig="")
    assert make_diarc(other, config=anywhere, use_estimator=False).config.gain_set == "retuned"


def test_pid_gains_follow_the_same_rule():
    lab = load_rig("lab4dof")
    assert make_pid(lab).gains == load_pid_gains()
    other = lab.replace(name="some_other_arm")
    d = derive_pid(other).gains
    assert make_pid(other).gains == d
    assert make_pid(lab, gains="derived").gains == d


def test_derived_pid_on_the_lab_rig_is_near_the_hand_tuned_one():
    """The C1 rule keeps the hand-tuned lab set's structure (kff from the valve, kp = omega_c kff)
    with a half-supply land drop and a crossover of 0.34 / Ts (docs/tuning.md)."""
    d = derive_pid(load_rig("lab4dof")).gains
    hand = load_pid_gains()
    assert_allclose(d.kff, hand.kff, rtol=0.15)
    assert_allclose(d.kp, hand.kp, rtol=0.4)
    assert np.all(np.array(d.kp) / np.array(d.kff) <= 0.34 / 0.025 * 1.01)


def test_c3_holds_the_payload_at_zero_in_its_estimator_too():
    """Section 5.2: C3 is C2 with theta_1 = 0, estimation initial values the same: its estimator
    adapts the other parameters with the payload held at 0 (c3_estimator = "paper")."""
    from hydrolog.control.diarc import PAYLOAD_HELD_P0, make_diarc_noload
    from hydrolog.sim import simulate

    lab = load_rig("lab4dof")
    c3 = make_diarc_noload(lab)
    assert c3.config.c3_estimator == "paper" and c3.estimator.cfg.p0_mass == PAYLOAD_HELD_P0
    c2 = make_diarc(lab)
    assert c2.estimator.cfg.p0_mass > 1.0 and c2.config.gains == c3.config.gains and c2.config.d1_max == c3.config.d1_max
    assert make_diarc_noload(lab, c3_estimator="joint").estimator.cfg.p0_mass == c2.estimator.cfg.p0_mass
    log = simulate("paper_sim", rig=lab, controller="diarc-noload", duration=3.0, seed=0, load_mass=10.0)
    from hydrolog.control.base import Sample

    c3.reset()
    for k in range(len(log)):
        r = log.frame.iloc[k]
        c3.step(Sample(t=r["t"], q=log.block("q")[k], pa=log.block("pa")[k], pb=log.block("pb")[k],
                       qref=log.block("qref")[k], ps=r["ps"]))
    assert c3.estimator.n_updates > 0 and abs(c3.estimator.theta_hat[0]) < 1e-3  # the payload stayed at 0
    assert c3.theta_control()[0] == 0.0


def test_c3_estimator_setting_is_checked(tmp_path):
    from hydrolog.errors import ConfigError

    p = tmp_path / "d.toml"
    p.write_text((RECIPES / "controllers" / "diarc.toml").read_text() + '\n')
    text = p.read_text().replace("[common]\n", '[common]\nc3_estimator = "sometimes"\n')
    p.write_text(text)
    with pytest.raises(ConfigError, match="c3_estimator"):
        load_diarc_config(p)


def _d2_zero(rig, g):
    """d2_hat's integral zero gamma2 / k3_si (1/s) of a derived set, shape (4,)."""
    theta2max = 1 / (0.7 * rig.hydraulics.bulk_modulus)
    return np.array(g.gains.gamma2) / (np.array(g.gains.k3) * theta2max)


def test_d1_bound_follows_the_files_tolerance_and_d2s_integral_stays_below_the_position_loop():
    rig = load_rig("bench4dof")  # 10 ms sampling: omega_3 / 10 would reach omega_1 on joint 1
    g = derive_diarc(rig)
    s = scan_joints(rig)
    Fc = np.array([j.friction.coulomb for j in rig.joints])
    assert_allclose(g.d1_max, Fc + rig.tolerances.link_mass * s.G_links_max, rtol=5e-3)
    loose = derive_diarc(rig.replace(tolerances=dataclasses.replace(rig.tolerances, link_mass=0.3)))
    assert_allclose(np.array(loose.d1_max) - g.d1_max, 0.2 * s.G_links_max, rtol=2e-2, atol=0.06)
    zero, k1 = _d2_zero(rig, g), np.array(g.gains.k1)
    loaded = s.G_max > 0  # the pitch joints: their zero stays below the position loop
    assert np.all(loaded[1:]) and np.all(zero[loaded] <= k1[loaded] / 2 * 1.01)


@pytest.mark.parametrize("name", RIGS)
def test_d2s_integral_sits_above_a_slow_position_loop_only_on_a_joint_no_gravity_loads(name, monkeypatch):
    from hydrolog.control.tuning import N_GAMMA2, N_GAMMA2_FREE, N_GAMMA2_POSITION

    rig = load_rig(name)
    g = derive_diarc(rig)
    s = scan_joints(rig)
    zero, k1 = _d2_zero(rig, g), np.array(g.gains.k1)
    w3 = np.minimum(1 / rig.sample_time, s.omega_v)
    assert s.G_max[0] == 0 and np.all(s.G_max[1:] > 0)  # the slew turns about a vertical axis
    free = (s.G_max == 0) & (k1 < w3 / N_GAMMA2_FREE)
    slow = np.minimum(w3 / N_GAMMA2, k1 / N_GAMMA2_POSITION)
    fast = np.minimum(w3 / N_GAMMA2_FREE, 2 * k1)  # omega_2 = 2 omega_1
    assert_allclose(zero, np.where(free, fast, slow), rtol=1e-2)
    assert np.all(zero <= w3 / N_GAMMA2_FREE * 1.01)  # a PI margin below the force loop everywhere
    assert np.all(zero[free] > k1[free])  # above the position loop where it is raised
    # the same joint with a gravity torque on it (a scan whose G_max is not 0) keeps the slow zero
    if free[0]:
        from hydrolog.control import tuning

        monkeypatch.setattr(tuning, "scan_joints", lambda rig, grid=tuning.GRID: dataclasses.replace(s, G_max=np.ones(4)))
        g2 = derive_diarc(rig)
        assert_allclose(_d2_zero(rig, g2)[0], slow[0], rtol=1e-2)


def test_deadband_comp_is_the_stated_overlap_or_the_configs_when_none_is_stated():
    from hydrolog.control.tuning import derive_deadband_comp

    lab = load_rig("lab4dof")
    db, why = derive_deadband_comp(lab)
    assert db == 0.1 and "hydraulics.valve_deadband" in why and "+-20 %" in why
    cfg = load_diarc_config().with_derived(lab)
    assert cfg.deadband_comp == 0.1 and cfg.deadband_width == load_diarc_config().deadband_width
    bench = load_rig("bench4dof")
    assert load_diarc_config().with_derived(bench).deadband_comp == bench.hydraulics.valve_deadband == 0.08
    unstated = lab.replace(hydraulics=dataclasses.replace(lab.hydraulics, valve_deadband=None))
    assert derive_diarc(unstated).deadband_comp is None
    assert load_diarc_config().with_derived(unstated).deadband_comp == load_diarc_config().deadband_comp
    # the lab's own hand-tuned file, as it stands (its 0.08 V), on the lab rig
    assert make_diarc(lab, use_estimator=False).config.deadband_comp == 0.08
