"""The rigid-body model: eq. 1, 3, 6-7 and their textbook properties."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from hydrolog.model.kinematics import load_jacobian, load_point

angles = arrays(np.float64, 4, elements=st.floats(-1.6, 1.6))
rates = arrays(np.float64, 4, elements=st.floats(-2.0, 2.0))
masses = st.floats(0.0, 15.0)


@settings(max_examples=200, deadline=None)
@given(q=angles, m=masses)
def test_mass_matrix_symmetric_positive_definite(rig, q, m):
    M = rig.arm.mass_matrix(q, m)
    np.testing.assert_allclose(M, M.T, rtol=0, atol=1e-12)
    assert np.linalg.eigvalsh(M).min() > 0


@settings(max_examples=100, deadline=None)
@given(q=angles, qd=rates, m=masses)
def test_mdot_minus_2c_is_skew(rig, q, qd, m):
    arm = rig.arm
    h = 1e-6  # central difference of M along the motion, independent of the closed form of C
    Mdot = (arm.mass_matrix(q + h * qd, m) - arm.mass_matrix(q - h * qd, m)) / (2 * h)
    N = Mdot - 2 * arm.coriolis(q, qd, m)
    np.testing.assert_allclose(N + N.T, 0, atol=1e-6 * max(1.0, np.abs(Mdot).max()))


@settings(max_examples=100, deadline=None)
@given(q=angles, qd=rates, qdd=rates, m=masses)
def test_regressor_times_theta_is_inverse_dynamics(rig, q, qd, qdd, m):
    arm = rig.arm
    np.testing.assert_allclose(arm.regressor(q, qd, qdd) @ arm.theta(m),
                               arm.inverse_dynamics(q, qd, qdd, m), rtol=1e-12, atol=1e-9)


def test_regressor_columns_are_named(rig):
    Y = rig.arm.regressor(np.zeros(4), np.zeros(4), np.zeros(4))
    assert Y.shape == (4, len(rig.arm.param_names)) == (4, 17)
    assert rig.arm.param_names[0] == "m_t"


@settings(max_examples=50, deadline=None)
@given(q=angles, qd=rates, qdd=rates)
def test_payload_column_is_point_mass_newton_euler(rig, q, qd, qdd):
    """Y_t = Jp^T (Jp qdd + Jpdot qd + g e_z), with Jpdot from a central difference along qd."""
    geom, g = rig.arm.geom, rig.gravity
    Jp = load_jacobian(geom, q)
    h = 1e-6
    Jpdot = (load_jacobian(geom, q + h * qd) - load_jacobian(geom, q - h * qd)) / (2 * h)
    expected = Jp.T @ (Jp @ qdd + Jpdot @ qd + np.array([0, 0, g]))
    np.testing.assert_allclose(rig.arm.load_column(q, qd, qdd), expected, rtol=1e-6, atol=1e-6)


def test_load_jacobian_is_derivative_of_load_point(rig):
    rng = np.random.default_rng(3)
    geom = rig.arm.geom
    for _ in range(20):
        q = rng.uniform(-1.5, 1.5, 4)
        h = 1e-6
        num = np.column_stack([(load_point(geom, q + h * e) - load_point(geom, q - h * e)) / (2 * h)
                               for e in np.eye(4)])
        np.testing.assert_allclose(load_jacobian(geom, q), num, atol=1e-8)


def test_mass_matrix_m11_is_reach_squared_for_the_payload(rig):
    """Appendix A: M_t,11 = x^2, x the horizontal reach of the load point."""
    arm = rig.arm
    q = np.array([0.4, 0.5, -0.7, 0.2])
    Mt = arm.mass_matrix(q, 1.0) - arm.mass_matrix(q, 0.0)
    x = np.hypot(*load_point(arm.geom, q)[:2])
    assert Mt[0, 0] == pytest.approx(x**2, rel=1e-12)
    np.testing.assert_allclose(Mt[0, 1:], 0, atol=1e-12)


def test_gravity_is_gradient_of_potential(rig):
    arm = rig.arm
    q = np.array([0.1, 0.6, -0.9, 0.3])

    def V(qq, m=4.0):
        from hydrolog.model.kinematics import body_positions
        z = body_positions(arm.geom, qq)[:, 2]
        return arm.g * (np.append(arm.masses, m) @ z)

    h = 1e-6
    num = np.array([(V(q + h * e) - V(q - h * e)) / (2 * h) for e in np.eye(4)])
    np.testing.assert_allclose(arm.gravity(q, 4.0), num, rtol=1e-7, atol=1e-7)


def test_forward_dynamics_inverts_inverse_dynamics(rig):
    arm = rig.arm
    rng = np.random.default_rng(5)
    for _ in range(20):
        q, qd, qdd = rng.uniform(-1, 1, (3, 4))
        tau = arm.inverse_dynamics(q, qd, qdd, 2.5, friction=False)
        np.testing.assert_allclose(arm.forward_dynamics(q, qd, tau, 2.5), qdd, atol=1e-9)


def test_friction_and_offset_enter_inverse_dynamics(rig):
    arm = rig.arm
    q, qd, qdd = np.array([0, 0.3, -0.5, 0.1]), np.array([0.1, -0.2, 0.0, 0.3]), np.zeros(4)
    diff = arm.inverse_dynamics(q, qd, qdd, 1.0) - arm.inverse_dynamics(q, qd, qdd, 1.0, friction=False)
    np.testing.assert_allclose(diff, arm.coulomb * np.sign(qd) + arm.viscous * qd + arm.offset)
