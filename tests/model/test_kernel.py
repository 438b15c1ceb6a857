"""The dynamics kernel (hydrolog.model.kernel) against the complex-step oracle, and its layout."""

import sys
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

sys.path.insert(0, str(Path(__file__).resolve().parent))
from complex_step import ComplexStepArm  # noqa: E402

from hydrolog.model.kernel import THETA, Kernel, MassProperties, payload_split  # noqa: E402

vec = arrays(np.float64, 4, elements=st.floats(-2.0, 2.0))


@settings(max_examples=60, deadline=None)
@given(q=vec, qd=vec, qdd=vec, qc=vec, R=st.floats(0.0, 0.3), s=st.floats(0.5, 1.5))
def test_kernel_equals_complex_step_oracle(rig, q, qd, qdd, qc, R, s):
    """Per body M_b, C_b, G_b, the columns and the momentum form, for any inertia per unit mass."""
    arm = rig.arm
    props = MassProperties.rods(arm.geom, arm.masses, arm.radii, inertia_scale=s, load_mass=1.0,
                                payload_radius=R)
    kern = Kernel(arm.geom, arm.g, props.ka, props.kp)
    M0, C0, G0 = ComplexStepArm(arm, props.ka, props.kp).terms(q, qd)
    M, C, G = kern.matrices(q, qd)
    np.testing.assert_allclose(M[0], M0, atol=1e-12)
    np.testing.assert_allclose(C[0], C0, atol=1e-12)
    np.testing.assert_allclose(G[0], G0, atol=1e-12)
    cols = kern.columns(q, qd, qdd, qc)[0]
    np.testing.assert_allclose(cols, np.einsum("bij,j->bi", M0, qdd) + np.einsum("bij,j->bi", C0, qc) + G0,
                               atol=1e-11)
    p, k, Gm = kern.momenta(q, qd)
    np.testing.assert_allclose(p[0], np.einsum("bij,j->bi", M0, qd), atol=1e-12)
    np.testing.assert_allclose(k[0], np.einsum("bji,j->bi", C0, qd), atol=1e-12)  # C_b^T qd
    np.testing.assert_allclose(Gm[0], G0, atol=1e-12)


def test_kernel_batches_like_single_states(rig):
    rng = np.random.default_rng(3)
    q, qd, qdd = rng.uniform(-1.5, 1.5, (3, 7, 4))
    kern = rig.arm.kernel
    batch = kern.columns(q, qd, qdd)
    for i in range(7):
        np.testing.assert_allclose(batch[i], kern.columns(q[i], qd[i], qdd[i])[0], rtol=0, atol=1e-13)


def test_payload_split_is_eq_3(rig):
    rng = np.random.default_rng(4)
    q, qd = rng.uniform(-1, 1, (2, 5, 4))
    M, _, _ = rig.arm.kernel.matrices(q, qd)
    links, Mt = payload_split(rig.arm.masses, M)
    np.testing.assert_allclose(links + 3.5 * Mt, rig.arm.mass_matrix(q, 3.5), atol=1e-12)


def test_theta_layout_names_the_groups(rig):
    names = rig.arm.param_names
    assert names[THETA.payload] == "m_t" and len(names) == THETA.size == 17
    assert [names[i] for i in range(17)][THETA.coulomb] == ["Fc_1", "Fc_2", "Fc_3", "Fc_4"]
    assert [names[i] for i in range(17)][THETA.offsets][-1] == "off_4"
    th = rig.arm.theta(2.0)
    np.testing.assert_array_equal(th[THETA.viscous], rig.arm.viscous)
    np.testing.assert_array_equal(th[THETA.link_masses], rig.arm.masses)
    assert THETA.indices("Fv") == list(range(9, 13))
