"""RLS (eq. 34-36): the plain function against the class, batch LS, bounds, gain reset."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hydrolog.estimation.batch import batch_ls, vif
from hydrolog.estimation.rls import NO_BOUND, RLS, _project_box_loop, _rls_step, project_box, rls_step, rls_update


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
    np.testing.assert_allclose(r.theta, th, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(r.P, P, rtol=1e-12, atol=1e-12)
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


@pytest.mark.parametrize("step", [rls_step, _rls_step], ids=["compiled", "plain"])
@pytest.mark.parametrize("bounded", [True, False])
def test_in_place_step_equals_the_textbook_update(step, bounded):
    """The in-place loop form (compiled, and its plain-Python source) against rls_update on
    blocks of 32 rows, with the covariance bound and the box active (estimates pushed out of
    it) or with neither."""
    rng = np.random.default_rng(7)
    n, m = 9, 32
    theta_true = rng.uniform(-1.0, 3.0, n)
    P_bar, lo, hi = np.full(n, 50.0), np.zeros(n), np.full(n, 2.0)
    th1, P1 = np.zeros(n), np.diag(np.full(n, 50.0))
    th2, P2 = th1.copy(), P1.copy()
    for k in range(200):
        phi = rng.normal(size=(m, n)) * (0.01 if k % 50 < 10 else 1.0)  # weak stretches wind P up
        y = phi @ theta_true + 0.1 * rng.normal(size=m)
        if bounded:
            th1, P1, e1 = rls_update(th1, P1, phi, y, 0.97, P_bar, lo, hi)
            e2 = step(th2, P2, phi, y, 0.97, P_bar, lo, hi)
        else:
            th1, P1, e1 = rls_update(th1, P1, phi, y, 0.97)
            e2 = step(th2, P2, phi, y, 0.97, NO_BOUND, NO_BOUND, NO_BOUND)
        np.testing.assert_allclose(e2, e1, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(th2, th1, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(P2, P1, rtol=1e-9, atol=1e-12)
    if bounded:
        assert (th1 == hi).any() or (th1 == lo).any()  # the box was active


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000))
def test_loop_projection_equals_project_box(seed):
    rng = np.random.default_rng(seed)
    n = 6
    A = rng.normal(size=(n, n))
    P = A @ A.T + 0.1 * np.eye(n)
    lo, hi = np.full(n, -1.0), np.full(n, 1.0)
    lo[0] = -np.inf
    theta = rng.normal(scale=2.0, size=n)
    ref = project_box(theta.copy(), P, lo, hi)
    got = theta.copy()
    _project_box_loop(got, P, lo, hi)
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)
