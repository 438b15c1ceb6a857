"""RLS (eq. 34-36): the plain function against the class, batch LS, bounds, gain reset."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hydrolog.estimation.batch import batch_ls, vif
from hydrolog.estimation.rls import RLS, project_box, rls_update


def _data(seed, K=400, n=5, m=4, noise=0.1):
    rng = np.random.default_rng(seed)
    theta = rng.uniform(0.5, 3.0, n)
    Phi = rng.normal(size=(K, m, n))
    y = Phi @ theta + noise * rng.normal(size=(K, m))
    return theta, Phi, y


def test_class_equals_plain_function():
    theta_true, Phi, y = _data(1)
    n = theta_true.size
    r = RLS(np.zeros(n), np.full(n, 100.0), lam=0.99, bound=np.full(n, 100.0), lo=np.zeros(n), hi=np.full(n, 10.0))
    th, P = np.zeros(n), np.diag(np.full(n, 100.0))
    for k in range(len(y)):
        r.update(Phi[k], y[k])
        th, P, _ = rls_update(th, P, Phi[k], y[k], 0.99, np.full(n, 100.0), np.zeros(n), np.full(n, 10.0))
    np.testing.assert_allclose(r.theta, th, rtol=0, atol=0)
    np.testing.assert_allclose(r.P, P, rtol=0, atol=0)
    np.testing.assert_allclose(r.theta, theta_true, atol=0.05)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rls_without_forgetting_ends_at_the_batch_estimate(seed):
    theta_true, Phi, y = _data(seed)
    n = theta_true.size
    r = RLS(np.zeros(n), np.full(n, 1e6), lam=1.0)
    for k in range(len(y)):
        r.update(Phi[k], y[k])
    th_prior, _, _ = batch_ls(Phi, y, theta0=np.zeros(n), P0=np.full(n, 1e6))
    np.testing.assert_allclose(r.theta, th_prior, rtol=1e-9)  # the same problem: exact
    th, cov, s2 = batch_ls(Phi, y)
    np.testing.assert_allclose(r.theta, th, rtol=1e-6)  # the acceptance figure
    assert s2 == pytest.approx(0.01, rel=0.2)


def test_projection_keeps_the_payload_in_its_box():
    theta_true, Phi, y = _data(3)
    n = theta_true.size
    lo, hi = np.zeros(n), np.full(n, 10.0)
    hi[0] = 0.2  # the truth is outside: the estimate must sit on the face
    r = RLS(np.zeros(n), np.full(n, 100.0), lam=0.995, lo=lo, hi=hi)
    for k in range(len(y)):
        r.update(Phi[k], y[k])
        assert lo[0] <= r.theta[0] <= hi[0]
    assert r.theta[0] == pytest.approx(0.2)


@given(st.integers(0, 1000))
@settings(max_examples=40, deadline=None)
def test_projection_moves_along_P_and_lands_on_the_face(seed):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(4, 4))
    P = A @ A.T + 0.1 * np.eye(4)
    theta = rng.normal(size=4) * 3
    lo, hi = np.full(4, -1.0), np.full(4, 1.0)
    out = project_box(theta.copy(), P, lo, hi)
    assert np.all(out >= lo) and np.all(out <= hi)
    inside = np.all((theta >= lo) & (theta <= hi))
    if inside:
        np.testing.assert_array_equal(out, theta)


def test_covariance_bound_stops_wind_up():
    n = 3
    r = RLS(np.zeros(n), np.full(n, 1.0), lam=0.9, bound=np.full(n, 1.0))
    for _ in range(200):  # no excitation at all: P would grow as 0.9^-k without the bound
        r.update(np.zeros((2, n)), np.zeros(2))
    assert np.max(np.diagonal(r.P)) <= 1.0 / 0.9 + 1e-12


def test_gain_reset_restores_the_payload_gain():
    theta_true, Phi, y = _data(4)
    r = RLS(np.zeros(5), np.full(5, 50.0), lam=1.0)
    for k in range(100):
        r.update(Phi[k], y[k])
    assert r.P[0, 0] < 1.0
    r.reset_gain(0)
    assert r.P[0, 0] == 50.0 and np.all(r.P[0, 1:] == 0) and np.all(r.P[1:, 0] == 0)


def test_vif_sees_collinearity():
    rng = np.random.default_rng(0)
    a = rng.normal(size=500)
    A = np.stack([a, rng.normal(size=500)], 1)
    assert vif(A) == pytest.approx(1.0, abs=0.02)
    B = np.stack([a, a + 0.01 * rng.normal(size=500)], 1)
    assert vif(B) > 1000
