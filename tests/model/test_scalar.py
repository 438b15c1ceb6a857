"""The kernel's one scalar form (hydrolog.model.scalar) against the batched kernel and the
complex-step oracle on random states, inertias, payload radii and masses: the body columns
(DIARC), the arm with its masses (the plant) and the momenta (the estimator)."""

import sys
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

sys.path.insert(0, str(Path(__file__).resolve().parent))
from complex_step import ComplexStepArm  # noqa: E402

from hydrolog.model import scalar  # noqa: E402
from hydrolog.model.kernel import Kernel, MassProperties, combine  # noqa: E402

vec = arrays(np.float64, 4, elements=st.floats(-2.5, 2.5))
BOTH = scalar.WANT_COLUMNS | scalar.WANT_MOMENTA


def _joint_matrix(row):
    """The 4x4 M of an output row (J1 and the pitch block; the slew decouples)."""
    x00, x01, x02, x11, x12, x22 = row[scalar.O_X:scalar.O_X + 6]
    M = np.zeros((4, 4))
    M[0, 0] = row[scalar.O_J1]
    M[1:, 1:] = [[x00, x01, x02], [x01, x11, x12], [x02, x12, x22]]
    return M


@settings(max_examples=60, deadline=None)
@given(q=vec, qd=vec, qdd=vec, qc=vec, R=st.floats(0.0, 0.3), s=st.floats(0.5, 1.5),
       m_t=st.floats(0.0, 20.0))
def test_scalar_form_equals_the_kernel_and_the_oracle(rig, q, qd, qdd, qc, R, s, m_t):
    arm = rig.arm
    props = MassProperties.rods(arm.geom, arm.masses, arm.radii, inertia_scale=s, load_mass=m_t,
                                payload_radius=R)
    kern = Kernel(arm.geom, arm.g, props.ka, props.kp)
    M0, C0, G0 = ComplexStepArm(arm, props.ka, props.kp).terms(q, qd)
    Mb, _, _ = kern.matrices(q, qd)
    pm, k, G = kern.momenta(q, qd)
    # the unit-mass bodies one by one (DIARC's columns, the estimator's momenta)
    out = np.full((5, scalar.OUT), np.nan)
    scalar.terms(scalar.fold(kern, np.eye(5)), q, qd, qdd, qc, BOTH, out)
    cols = out[:, scalar.O_COL:scalar.O_COL + 4]
    np.testing.assert_allclose(cols, kern.columns(q, qd, qdd, qc)[0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(cols, np.einsum("bij,j->bi", M0, qdd) + np.einsum("bij,j->bi", C0, qc) + G0,
                               atol=1e-11)
    for b in range(5):
        np.testing.assert_allclose(_joint_matrix(out[b]), Mb[0, b], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out[:, scalar.O_P:scalar.O_P + 4], pm[0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out[:, scalar.O_F:scalar.O_F + 4], (G - k)[0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out[:, scalar.O_P:scalar.O_P + 4], np.einsum("bij,j->bi", M0, qd), atol=1e-12)
    # the arm with its masses (the plant): M and h = C qd + G
    arm_out = scalar.output()
    scalar.terms(scalar.fold(kern, props.m), q, qd, np.zeros(4), qd, scalar.WANT_COLUMNS, arm_out)
    M = combine(props.m, Mb)[0]
    scale = 1.0 + np.abs(M).max()
    np.testing.assert_allclose(_joint_matrix(arm_out[0]), M, rtol=1e-12, atol=1e-13 * scale)
    np.testing.assert_allclose(M, np.einsum("b,bij->ij", props.m, M0), atol=1e-11 * scale)
    np.testing.assert_allclose(arm_out[0, scalar.O_COL:scalar.O_COL + 4],
                               combine(props.m, kern.columns(q, qd, np.zeros(4)))[0], rtol=1e-11,
                               atol=1e-11 * scale)


def test_rows_of_many_samples_are_each_samples_own(rig):
    """The estimator's sample loop carries nothing from one sample to the next."""
    kern = rig.arm.kernel
    rng = np.random.default_rng(5)
    q, qd = rng.uniform(-2, 2, (2, 9, 4))
    p, f = np.empty((9, 20)), np.empty((9, 20))
    scalar.momentum_force_rows(kern.kw, q, qd, p, f)
    for n in (8, 0, 4):
        p1, f1 = np.empty((1, 20)), np.empty((1, 20))
        scalar.momentum_force_rows(kern.kw, q[n:n + 1], qd[n:n + 1], p1, f1)
        np.testing.assert_array_equal(p1[0], p[n])
        np.testing.assert_array_equal(f1[0], f[n])
    pm, k, G = kern.momenta(q, qd)
    np.testing.assert_allclose(p, pm.reshape(9, 20), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(f, (G - k).reshape(9, 20), rtol=1e-12, atol=1e-12)
