"""Actuator geometry (eq. 2) and hydraulics (eq. 4-5)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from hydrolog.model import hydraulics as hy


def test_mu_is_derivative_of_length(rig):
    acts = rig.actuators
    for q in np.linspace([j.q_min for j in rig.joints], [j.q_max for j in rig.joints], 9):
        h = 1e-6
        num = (acts.length(q + h) - acts.length(q - h)) / (2 * h)
        np.testing.assert_allclose(acts.mu(q), num, rtol=1e-7)
        num2 = (acts.mu(q + h) - acts.mu(q - h)) / (2 * h)
        np.testing.assert_allclose(acts.dmu_dq(q), num2, rtol=1e-6, atol=1e-9)


def test_torque_is_mu_times_cylinder_force(rig):
    acts = rig.actuators
    q = np.array([0.2, 0.4, -0.8, 0.1])
    pa, pb = np.full(4, 3e6), np.full(4, 1e6)
    F = pa * acts.area_a - pb * acts.area_b
    np.testing.assert_allclose(acts.torque(q, pa, pb), acts.mu(q) * F)
    assert acts.area_a[0] == acts.area_b[0]  # the rotary actuator is symmetric
    assert np.all(acts.area_b[1:] < acts.area_a[1:])


def _valve_args(rig, pa, pb):
    acts = rig.actuators
    x = acts.piston_position(np.array([0.0, 0.4, -0.8, 0.0]))
    Va, Vb = acts.chamber_volumes(x)
    kq = np.array([j.valve.kq for j in rig.joints])
    h = rig.hydraulics
    return dict(pa=pa, pb=pb, ps=h.supply_pressure, pt=h.tank_pressure, kq=kq,
                V_a=Va, V_b=Vb, A_a=acts.area_a, A_b=acts.area_b)


pressures = arrays(np.float64, 4, elements=st.floats(0.5e6, 7.5e6))
volts = arrays(np.float64, 4, elements=st.floats(-10, 10).filter(lambda v: abs(v) > 1e-6))


@settings(max_examples=200, deadline=None)
@given(u=volts, pa=pressures, pb=pressures)
def test_valve_map_and_inverse_round_trip_across_the_sign_switch(rig, u, pa, pb):
    a = _valve_args(rig, pa, pb)
    Qa, Qb = hy.valve_flows(u, a["pa"], a["pb"], a["ps"], a["pt"], a["kq"])
    QL = hy.load_flow(Qa, Qb, a["V_a"], a["V_b"], a["A_a"], a["A_b"])
    # eq. 5 in the paper's lumped form gives the same load flow
    g = hy.load_flow_gain(np.sign(u), **{k: a[k] for k in ("pa", "pb", "ps", "pt", "kq", "V_a", "V_b", "A_a", "A_b")})
    np.testing.assert_allclose(QL, u * g, rtol=1e-9)
    u_back = hy.valve_voltage(QL, **a)
    np.testing.assert_allclose(u_back, u, rtol=1e-9, atol=1e-12)
    assert np.all(np.sign(QL) == np.sign(u))


def test_valve_voltage_saturates(rig):
    a = _valve_args(rig, np.full(4, 2e6), np.full(4, 2e6))
    u = hy.valve_voltage(np.full(4, 1.0), **a, u_max=10.0)
    np.testing.assert_array_equal(u, 10.0)


def test_eq4_load_force_rate_matches_chamber_rates(rig):
    """beta^-1 dF_L/dt = -A_O xdot + Q_L (eq. 4 with mu qdot = xdot)."""
    acts = rig.actuators
    a = _valve_args(rig, np.full(4, 3e6), np.full(4, 2e6))
    u, xdot, beta = np.array([2.0, -3.0, 1.0, -0.5]), np.array([0.01, -0.02, 0.0, 0.03]), 1.2e9
    Qa, Qb = hy.valve_flows(u, a["pa"], a["pb"], a["ps"], a["pt"], a["kq"])
    dpa, dpb = hy.pressure_rates(Qa, Qb, xdot, a["pa"], a["pb"], a["V_a"], a["V_b"], acts.area_a,
                                 acts.area_b, beta, 0.0)
    Fdot = dpa * acts.area_a - dpb * acts.area_b
    rhs = -hy.a_o(a["V_a"], a["V_b"], acts.area_a, acts.area_b) * xdot + hy.load_flow(
        Qa, Qb, a["V_a"], a["V_b"], acts.area_a, acts.area_b)
    np.testing.assert_allclose(Fdot / beta, rhs, rtol=1e-12)


def test_signed_sqrt_is_continuous_and_odd():
    p = hy.P_LAMINAR
    assert abs(hy.signed_sqrt(p * (1 + 1e-9)) - hy.signed_sqrt(p * (1 - 1e-9))) < 1e-6
    np.testing.assert_allclose(hy.signed_sqrt(-4e6), -2000.0)
    np.testing.assert_allclose(hy.signed_sqrt(0.0), 0.0)
