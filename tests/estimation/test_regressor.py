"""The estimator's body terms equal the complex-step oracle (tests/model/complex_step.py)."""

import sys
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "model"))
from complex_step import ComplexStepArm  # noqa: E402

from hydrolog.estimation.regressor import BodyTerms  # noqa: E402

vec = arrays(float, 4, elements=st.floats(-1.5, 1.5))


@given(q=vec, qd=vec)
@settings(max_examples=40, deadline=None)
def test_momenta_energy_gradients_and_gravity_match_arm_terms(rig, q, qd):
    p, k, G = BodyTerms(rig.arm).compute(q[None], qd[None])
    M, C, G0 = ComplexStepArm(rig.arm).terms(q, qd)
    np.testing.assert_allclose(p[0], np.einsum("bij,j->bi", M, qd), atol=1e-12)
    np.testing.assert_allclose(k[0], np.einsum("bji,j->bi", C, qd), atol=1e-12)  # C_b^T qd
    np.testing.assert_allclose(G[0], G0, atol=1e-12)


def test_column_identity_reproduces_the_regressor(rig):
    """d/dt(M_b qd) - C_b^T qd + G_b = M_b qdd + C_b qd + G_b along a trajectory."""
    bt = BodyTerms(rig.arm)
    t = np.linspace(0, 1, 2001)
    q = np.stack([0.3 * np.sin(2 * t), 0.4 + 0.2 * np.cos(3 * t), -0.8 + 0.3 * np.sin(t), 0.2 * np.cos(2 * t)], 1)
    qd = np.gradient(q, t, axis=0)
    qdd = np.gradient(qd, t, axis=0)
    p, k, G = bt.compute(q, qd)
    lhs = np.gradient(p, t, axis=0) - k + G
    i = 1000
    ref = rig.arm.body_columns(q[i], qd[i], qdd[i])
    np.testing.assert_allclose(lhs[i], ref, atol=2e-5)


def test_compiled_regressor_and_rows_equal_the_numpy_forms(rig, monkeypatch):
    """filtered_regressor and PayloadEstimator.rows run as compiled loops when numba imports:
    the same numbers as their numpy forms (Phi bit for bit; the rows to rounding), rest
    weights included."""
    import hydrolog.estimation.estimator as E

    est = E.PayloadEstimator(rig)
    rng = np.random.default_rng(5)
    x, xf = rng.normal(size=(2, 50, E.N_CH))
    y, Phi = E.filtered_regressor(x, xf, 0.05)
    rows = est.rows(y, Phi)
    monkeypatch.setattr(E, "HAVE_NUMBA", False)
    y0, Phi0 = E.filtered_regressor(x, xf, 0.05)
    np.testing.assert_array_equal(Phi, Phi0)
    np.testing.assert_array_equal(y, y0)
    assert est.cfg.v_min > 0 and (np.abs(Phi0[:, range(4), range(9, 13)]) < est.cfg.v_min).any()
    for a, b in zip(rows, est.rows(y0, Phi0)):
        np.testing.assert_allclose(a, b, rtol=1e-14, atol=1e-14)
