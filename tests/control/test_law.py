"""DIARC's compiled law (hydrolog.control.law): the same numbers as the numpy form of its
pieces on the batched kernel, and compiled by numba the same as its source run as plain Python."""

import numpy as np
import pytest

from hydrolog.compiled import HAVE_NUMBA
from hydrolog.control import diarc as D
from hydrolog.control import law
from hydrolog.model.kernel import THETA


def test_force_law_equals_the_numpy_pieces_on_random_states(rig):
    """F_Ld, k2s1 and the errors of eq. 10-15, 29 at random states against the kernel's
    regressor (eq. 13) and the elementwise pieces applied to arrays."""
    c = D.make_diarc(rig, use_estimator=False)
    cfg, g = c.config, c.config.gains
    rng = np.random.default_rng(4)
    d = np.arange(4)
    for _ in range(40):
        q, qref = rng.uniform(-1, 1, 4), rng.uniform(-1, 1, 4)
        qd, qd_d, qdd_d = rng.uniform(-1, 1, 4), rng.uniform(-1, 1, 4), rng.uniform(-3, 3, 4)
        th = rig.arm.theta(rng.uniform(0, 10)) * rng.uniform(0.7, 1.3, THETA.size)
        c.d1_hat = rng.uniform(-5, 5, 4)
        F, out = c._force(q, qd, qref, qd_d, qdd_d, th)
        Z1, qd_eq, Z2, qdd_eq = D.step_one(q, qref, qd, qd_d, qdd_d, np.array(g.k1))
        Y = rig.arm.regressor(q, qd, qdd_eq, qd_c=qd_eq)
        Y[d, THETA.coulomb.start + d] = np.tanh(qd_eq / cfg.coulomb_velocity)
        mu = rig.actuators.mu(q)
        k2s1 = D.robust_gain(np.array(cfg.d1_max), c.theta_m_norm, np.linalg.norm(Y, axis=1),
                             np.array(cfg.nu1), cfg.eta1)
        F_ref, F1 = D.virtual_force(Y @ th, mu, Z2, c.d1_hat, np.array(g.k2), k2s1)
        np.testing.assert_allclose(F, F_ref, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(out[law.D_K2S1], k2s1, rtol=1e-12)
        np.testing.assert_allclose(out[law.D_FLDA1], F1, rtol=1e-12, atol=1e-9)
        np.testing.assert_array_equal(out[law.D_Z2], Z2)


_RUN = """
import json, sys
import numpy as np
from hydrolog.compiled import HAVE_NUMBA
from hydrolog.control import diarc as D, law
from hydrolog.rig import load_rig
from hydrolog.sim import simulate
rig = load_rig("lab4dof")
c = D.make_diarc(rig, use_estimator=False)
rng = np.random.default_rng(7)
rows = []
for _ in range(30):
    q, qref = rng.uniform(-1, 1, 4), rng.uniform(-1, 1, 4)
    qd, qdd = rng.uniform(-1, 1, 4), rng.uniform(-3, 3, 4)
    rd = rng.uniform(-2, 2, (3, 4))
    pa, pb = rng.uniform(1e6, 8e6, 4), rng.uniform(1e6, 8e6, 4)
    th = rig.arm.theta(rng.uniform(0, 10)) * rng.uniform(0.7, 1.3, 17)
    d1, d2 = rng.uniform(-20, 20, 4), rng.uniform(-1e-4, 1e-4, 4)
    u, diag = np.empty(4), np.empty((len(law.DIAG), 4))
    law.diarc_law(c._kc, c._pj, c._sc, q, pa, pb, qref, qd, qdd, rd, th, 9e6, 1e5, 0.025, d1, d2, u, diag)
    rows.append([*u, *diag.ravel(), *d1, *d2])
log = simulate("load_steps", controller="diarc", duration=1.5)
print(json.dumps({"numba": HAVE_NUMBA, "rows": rows, "log": log.frame.to_numpy(float).tolist()}))
"""


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed: only the plain path exists")
def test_compiled_law_equals_plain_python(python_json):
    """The law on random states, and 1.5 s of DIARC with its estimator in closed loop: numba's
    compiled code against the same source with numba blocked."""
    plain, compiled = python_json(_RUN, block_numba=True), python_json(_RUN)
    assert plain["numba"] is False and compiled["numba"] is True
    np.testing.assert_allclose(compiled["rows"], plain["rows"], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(compiled["log"], plain["log"], rtol=1e-9, atol=1e-9)
