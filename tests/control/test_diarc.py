"""DIARC (C2) and DIARC without payload (C3): the parts of section 3.1 and the closed loop."""


import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from hydrolog.control import Sample, make_controller
from hydrolog.control import diarc as D
from hydrolog.control.filters import (FadingMemoryFilter, ReferenceDifferentiator,
                                      fading_memory_gains, fading_memory_update,
                                      reference_derivatives)
from hydrolog.errors import ConfigError, ControlError
from hydrolog.model import hydraulics as hyd
from hydrolog.model.kernel import THETA
from hydrolog.sim import Plant, nominal_rig


def phi_1m(arm, q, qd, qd_eq, qdd_eq, coulomb_velocity):
    """The regressor of eq. 13 from the batched kernel, (4, 17): phi_1m^T theta = M qdd_eq +
    C(q, qd) qd_eq + G + friction, s(qd) = tanh(qd_eq / coulomb_velocity) (control/diarc.py notes)."""
    Y = arm.regressor(q, qd, qdd_eq, qd_c=qd_eq)
    d = np.arange(4)
    Y[d, THETA.coulomb.start + d] = np.tanh(qd_eq / coulomb_velocity)
    return Y


class TrueTheta:
    """An estimator stand-in that knows the truth (the 'true parameters' of the tests)."""

    def __init__(self, rig, m):
        self.rig, self.m = rig, m
        self.reset()

    def reset(self):
        self.theta_hat = self.rig.arm.theta(self.m)
        self.m_hat, self.ci95, self.events = self.m, (self.m, self.m), []

    def update(self, sample):
        return None


# ----------------------------------------------------------------- eq. 25 projection


@settings(max_examples=200, deadline=None)
@given(
    d0=arrays(float, 4, elements=st.floats(-1.0, 1.0)),
    rates=arrays(float, (20, 4), elements=st.floats(-1e4, 1e4)),
    dts=arrays(float, 20, elements=st.floats(1e-4, 0.5)),
    dmax=arrays(float, 4, elements=st.floats(1e-3, 10.0)),
)
def test_projection_never_leaves_its_bound(d0, rates, dts, dmax):
    d = np.clip(d0 * dmax, -dmax, dmax)
    for r, dt in zip(rates, dts):
        d = D.project_d(d, r, dmax, dt)
        assert np.all(np.abs(d) <= dmax)


def test_projection_freezes_only_outward_motion():
    dmax = np.array([1.0, 1.0, 1.0, 1.0])
    d = np.array([1.0, -1.0, 1.0, 0.2])
    rate = np.array([5.0, -5.0, -5.0, 1.0])
    out = D.project_d(d, rate, dmax, 0.025)
    # at the bound and pushing out: frozen; at the bound pushing in, or inside: integrated
    np.testing.assert_allclose(out, [1.0, -1.0, 1.0 - 0.125, 0.225])


# ----------------------------------------------------------------- eq. 5 and its inverse


@pytest.mark.parametrize("pa,pb", [(2.5e6, 3.0e6), (5.0e6, 1.5e6), (1.0e6, 6.0e6)])
def test_valve_inverse_round_trips_eq5_across_the_sign_switch(rig, pa, pb):
    acts = rig.actuators
    kq = np.array([j.valve.kq for j in rig.joints])
    h = rig.hydraulics
    q = np.array([0.1, 0.4, -0.8, 0.1])
    Va, Vb = acts.chamber_volumes(acts.piston_position(q))
    pa, pb = np.full(4, pa), np.full(4, pb)
    for Q in np.linspace(-4e-4, 4e-4, 41):  # both signs and zero
        Q_L = np.full(4, Q) * [1.0, -0.5, 0.7, -1.0]
        u = D.valve_command(Q_L, pa, pb, h.supply_pressure, h.tank_pressure, kq, Va, Vb,
                            acts.area_a, acts.area_b, u_max=None)
        assert np.all(np.sign(u) == np.sign(Q_L))
        Qa, Qb = hyd.valve_flows(u, pa, pb, h.supply_pressure, h.tank_pressure, kq)
        np.testing.assert_allclose(hyd.load_flow(Qa, Qb, Va, Vb, acts.area_a, acts.area_b), Q_L,
                                   rtol=1e-12, atol=1e-18)


def test_valve_command_saturates(rig):
    acts = rig.actuators
    kq = np.array([j.valve.kq for j in rig.joints])
    h = rig.hydraulics
    Va, Vb = acts.chamber_volumes(acts.stroke / 2)
    u = D.valve_command(np.array([1.0, -1.0, 1e-2, -1e-2]), np.full(4, 3e6), np.full(4, 3e6),
                        h.supply_pressure, h.tank_pressure, kq, Va, Vb, acts.area_a, acts.area_b,
                        u_max=np.full(4, 10.0))
    np.testing.assert_array_equal(u, [10.0, -10.0, 10.0, -10.0])


def test_deadband_inverse_adds_the_deadband_away_from_zero(rig):
    acts = rig.actuators
    kq = np.array([j.valve.kq for j in rig.joints])
    h = rig.hydraulics
    Va, Vb = acts.chamber_volumes(acts.stroke / 2)
    args = (np.full(4, 3e6), np.full(4, 3e6), h.supply_pressure, h.tank_pressure, kq, Va, Vb,
            acts.area_a, acts.area_b, np.full(4, 10.0))
    Q = np.array([2e-4, -2e-4, 0.0, 1e-6])
    u0 = D.valve_command(Q, *args)
    u1 = D.valve_command(Q, *args, deadband=0.08, width=0.02)
    np.testing.assert_allclose(u1[:2] - u0[:2], [0.08, -0.08], rtol=1e-9)
    assert u1[2] == 0.0
    np.testing.assert_allclose(u1, u0 + 0.08 * np.tanh(u0 / 0.02), rtol=1e-12)
    assert abs(u1[3]) < 0.08  # smoothed through zero: no jump for a tiny flow


# ----------------------------------------------------------------- differentiators


def test_reference_derivatives_exact_for_a_quartic_on_jittered_stamps():
    rng = np.random.default_rng(1)
    t = np.cumsum(0.025 + rng.uniform(-0.003, 0.003, 5))
    c = np.array([0.3, -0.2, 0.5, 0.1, -0.4])
    q = np.polynomial.polynomial.polyval(t, c)
    d = reference_derivatives(t, np.column_stack([q, 2 * q]), order=3)
    dc = np.polynomial.polynomial.polyder(c)
    for k in range(3):
        np.testing.assert_allclose(d[k], np.polynomial.polynomial.polyval(t[-1], dc) * np.array([1.0, 2.0]), rtol=1e-7)
        dc = np.polynomial.polynomial.polyder(dc)


def test_reference_differentiator_calls_the_plain_function():
    rd = ReferenceDifferentiator(2, window=4)
    t = np.arange(10) * 0.025
    v = np.column_stack([np.sin(t), np.cos(3 * t)])
    for k in range(10):
        out = rd.update(t[k], v[k])
        lo = max(0, k - 3)
        np.testing.assert_array_equal(out, reference_derivatives(t[lo:k + 1], v[lo:k + 1], 3))


def test_fading_memory_filter_tracks_constant_acceleration_and_matches_plain_steps():
    dt = 0.025
    f = FadingMemoryFilter(1, 25.0, dt)
    g = fading_memory_gains(np.exp(-25.0 * dt))
    state = None
    for k in range(200):
        t = k * dt
        z = np.array([0.1 + 0.3 * t - 0.7 * t * t])
        x, v, a = f.update(z, dt)
        state = (z, np.zeros(1), np.zeros(1)) if state is None else fading_memory_update(state, z, dt, g)
        np.testing.assert_array_equal(v, state[1])
    np.testing.assert_allclose([x[0], v[0], a[0]], [z[0], 0.3 - 1.4 * t, -1.4], rtol=1e-9)


# ----------------------------------------------------------------- the controller


def test_one_step_equals_the_plain_functions(rig):
    """The class's first step recomputed from the textbook functions (qd_hat = 0, reference at rest)."""
    est = TrueTheta(rig, 5.0)
    c = D.make_diarc(rig, estimator=est)
    q = np.array([0.05, 0.42, -0.78, 0.03])
    qref = np.array([0.0, 0.4, -0.8, 0.0])
    pa = np.array([3.1e6, 4.2e6, 3.9e6, 3.5e6])
    pb = np.array([3.0e6, 2.0e6, 2.5e6, 2.9e6])
    u = c.step(Sample(0.0, q, pa, pb, qref))
    cfg = c.config
    g = cfg.gains
    z4 = np.zeros(4)
    Z1, qd_eq, Z2, qdd_eq = D.step_one(q, qref, z4, z4, z4, np.array(g.k1))
    Y = phi_1m(rig.arm, q, z4, qd_eq, qdd_eq, cfg.coulomb_velocity)
    mu = rig.actuators.mu(q)
    k2s1 = D.robust_gain(np.array(cfg.d1_max), c.theta_m_norm, np.linalg.norm(Y, axis=1), np.array(cfg.nu1),
                         cfg.eta1)
    F_Ld, _ = D.virtual_force(Y @ rig.arm.theta(5.0), mu, Z2, z4, np.array(g.k2), k2s1)
    acts = rig.actuators
    Z3 = acts.force(pa, pb) - F_Ld
    Va, Vb = acts.chamber_volumes(acts.piston_position(q))
    A_O = hyd.a_o(Va, Vb, acts.area_a, acts.area_b)
    leak = -(acts.area_a / Va + acts.area_b / Vb) * (pa - pb)
    dF = c.diagnostics()["dF_Ldc"]  # the eq. 19 difference is checked on its own below
    phi2 = leak * acts.leakage - c.theta2 * dF
    k2s2 = D.robust_gain(np.array(cfg.d2_max), 1.0, np.abs(leak) * c.leak_max + np.abs(dF) * c.theta2max,
                         np.array(cfg.nu2), cfg.eta2)
    Q = D.virtual_flow(A_O, mu, z4, phi2, Z2, Z3, z4, c.omega12, c.k3_si, k2s2)
    h = rig.hydraulics
    u_ref = D.valve_command(Q, pa, pb, h.supply_pressure, h.tank_pressure, c.kq, Va, Vb,
                            acts.area_a, acts.area_b, c.u_max, cfg.deadband_comp, cfg.deadband_width)
    np.testing.assert_allclose(u, u_ref, rtol=1e-12, atol=1e-12)
    # eq. 19 at rest: only dF_Ld/dt of qd_eq = -k1 Z1 moving ... which is zero with qd = 0
    np.testing.assert_allclose(dF, 0.0, atol=1e-6)


def test_eq19_difference_matches_the_force_along_the_motion(rig):
    """dF_Ldc equals (F_Ld(next sample) - F_Ld(previous)) / 2 dt of the force law on a smooth motion."""
    est = TrueTheta(rig, 5.0)
    c = D.make_diarc(rig, estimator=est)
    q0 = np.array([0.1, 0.4, -0.8, 0.1])
    w = np.array([0.3, 0.2, -0.25, 0.4])
    t = 0.3
    q, qd, qdd = q0 + np.sin(w * t), w * np.cos(w * t), -w * w * np.sin(w * t)
    ref = lambda s: q0 + 0.9 * np.sin(w * s)  # noqa: E731
    rd = lambda s: 0.9 * w * np.cos(w * s)  # noqa: E731
    rdd = lambda s: -0.9 * w * w * np.sin(w * s)  # noqa: E731
    th = rig.arm.theta(5.0)
    F = lambda s: c._force(q0 + np.sin(w * s), w * np.cos(w * s), ref(s), rd(s), rdd(s), th)[0]  # noqa: E731
    h = 1e-4
    numeric = (F(t + h) - F(t - h)) / (2 * h)
    # the controller's own eq. 19 step with exact inputs
    rddd = -0.9 * w**3 * np.cos(w * t)
    fwd = []
    for s in (h, -h):
        fwd.append(c._force(q + s * qd, qd + s * qdd, ref(t) + s * rd(t) + s * s / 2 * rdd(t) + s**3 / 6 * rddd,
                            rd(t) + s * rdd(t) + s * s / 2 * rddd, rdd(t) + s * rddd, th)[0])
    np.testing.assert_allclose((fwd[0] - fwd[1]) / (2 * h), numeric, rtol=1e-4, atol=1e-3)


def test_c3_holds_the_payload_at_zero(rig):
    c2 = make_controller("diarc", rig, estimator=TrueTheta(rig, 5.0))
    c3 = make_controller("diarc-noload", rig, estimator=TrueTheta(rig, 5.0))
    assert c2.theta_control()[0] == 5.0
    assert c3.theta_control()[0] == 0.0
    np.testing.assert_array_equal(c2.theta_control()[1:], c3.theta_control()[1:])
    s = Sample(0.0, np.array([0.0, 0.4, -0.8, 0.0]), np.full(4, 4e6), np.full(4, 3e6),
               np.array([0.0, 0.4, -0.8, 0.0]))
    assert not np.allclose(c2.step(s), c3.step(s))


def test_commands_are_deterministic_and_held_through_dropouts(rig):
    rng = np.random.default_rng(3)
    samples = []
    for k in range(30):
        q = np.array([0.0, 0.4, -0.8, 0.0]) + 1e-3 * rng.standard_normal(4)
        pa, pb = 3e6 + 1e5 * rng.standard_normal(4), 3e6 + 1e5 * rng.standard_normal(4)
        if k == 12:
            q = q * np.nan
        samples.append(Sample(k * 0.025, q, pa, pb, np.array([0.0, 0.4, -0.8, 0.0]) + 0.01 * k))
    a = D.make_diarc(rig, use_estimator=False)
    b = D.make_diarc(rig, use_estimator=False)
    ua = np.array([a.step(s) for s in samples])
    ub = np.array([b.step(s) for s in samples])
    np.testing.assert_array_equal(ua, ub)
    np.testing.assert_array_equal(ua[12], ua[11])  # held through the NaN sample
    a.reset()
    np.testing.assert_array_equal(np.array([a.step(s) for s in samples]), ua)


def test_z1_decays_exponentially_in_the_ideal_plant(rig):
    """True parameters, no disturbance: Z1 from a 0.6 deg offset decays like exp(-lambda t).

    The simulator's ideal plant (nominal rig, model friction, no noise, no deadband); the
    controller knows the payload and, the valve having no deadband, compensates none.
    """
    qref = np.array([0.0, 0.4, -0.8, 0.0])
    z0 = np.radians([0.6, -0.6, 0.6, -0.6])
    plant = Plant(nominal_rig(rig), 5.0, ideal=True, q0=qref + z0)
    c = D.make_diarc(rig, estimator=TrueTheta(rig, 5.0), deadband_comp=0.0)
    dt = rig.sample_time
    Z = []
    for k in range(int(2.0 / dt)):
        m = plant.measure(None)
        Z.append(m.q - qref)
        plant.step(c.step(Sample(k * dt, m.q, m.pa, m.pb, qref, m.ps)), dt)
    Z = np.abs(np.array(Z))
    t = np.arange(len(Z)) * dt
    # exponential envelope: |Z1(t)| <= 1.5 |Z1(0)| exp(-lambda t) with lambda = 2/s, every joint
    envelope = 1.5 * np.abs(z0) * np.exp(-2.0 * t)[:, None]
    assert np.all(Z <= envelope), np.degrees(Z.max(0))
    assert np.all(Z[-1] < 0.05 * np.abs(z0))
    # and the first 0.2 s already remove 90 % of it
    assert np.all(Z[int(0.2 / dt)] < 0.1 * np.abs(z0))


# ----------------------------------------------------------------- config and errors


def test_config_names_bad_keys(tmp_path):
    good = D.DEFAULT_CONFIG.read_text()
    p = tmp_path / "c.toml"
    p.write_text(good.replace("k2 = [300.0", "kk2 = [300.0", 1).replace("[retuned]\n", "[retuned]\n", 1))
    with pytest.raises(ConfigError, match=r"unknown key '(table1|retuned)\.kk2'"):
        D.load_diarc_config(p)
    p.write_text(good.replace("k1 = [10.0, 16.0, 16.0, 16.0]", "k1 = [10.0, 16.0]"))
    with pytest.raises(ConfigError, match=r"'retuned\.k1' must be a list of 4 numbers"):
        D.load_diarc_config(p)
    with pytest.raises(ConfigError, match="no such controller config"):
        D.load_diarc_config(tmp_path / "missing.toml")


def test_both_gain_sets_are_documented_and_selectable(rig):
    cfg = D.load_diarc_config()
    names = dict(cfg.sets)
    assert set(names) >= {"table1", "retuned"}
    assert names["table1"].k1 == (100.0, 70.0, 55.0, 90.0)  # paper Table 1
    assert names["table1"].gamma2 == (6e-7, 8.6e-7, 9e-8, 3e-7)
    c = D.make_diarc(rig, gains="table1", use_estimator=False)
    np.testing.assert_array_equal(c.k1, [100.0, 70.0, 55.0, 90.0])
    with pytest.raises(ConfigError, match="no gain set 'nope'"):
        D.make_diarc(rig, gains="nope")


def test_unknown_controller_and_option(rig):
    with pytest.raises(ControlError, match="unknown controller 'diark'"):
        make_controller("diark", rig)
    with pytest.raises(ControlError, match="unknown DIARC option.*bogus"):
        make_controller("diarc", rig, bogus=1)


def test_model_rig_option_takes_a_calibrated_rig_file(rig, tmp_path):
    import dataclasses

    from hydrolog.rig import rig_to_toml

    joints = list(rig.joints)
    joints[1] = dataclasses.replace(joints[1], link=dataclasses.replace(joints[1].link, mass=6.5))
    p = tmp_path / "calibrated.toml"
    p.write_text(rig_to_toml(rig.replace(joints=tuple(joints), sample_time=0.01)))
    c = make_controller("diarc", rig, model_rig=str(p), use_estimator=False)
    assert c.arm.masses[1] == 6.5
    assert c.rig.sample_time == rig.sample_time  # the loop's rate is the running rig's
    assert c.theta_control()[2] == 6.5
