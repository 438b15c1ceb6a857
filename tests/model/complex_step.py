"""The test oracle of the dynamics kernel: M, C, G of every body from the Jacobians
(hydrolog.model.kinematics), C from the Christoffel symbols of M with dM/dq by complex step
(exact to rounding).  Independent of hydrolog.model.kernel's closed form; Pinocchio checks
the same model in tests/model/test_urdf.py."""

from __future__ import annotations

import numpy as np

from hydrolog.model.kinematics import body_jacobians, link_directions

_H = 1e-30  # complex-step size: derivatives exact to rounding
_PITCH = np.eye(4)[1:]  # M does not depend on q1 (slew symmetry)


class ComplexStepArm:
    """Unit-mass M_b, C_b, G_b of the 5 bodies of ``arm`` (a hydrolog.model.Arm) at one state."""

    def __init__(self, arm, ka=None, kp=None):
        self.geom = arm.geom
        self.g = arm.g
        self.coeffs = arm.geom.coeffs
        self.ka = arm.kernel.ka if ka is None else np.asarray(ka, float)
        self.kp = arm.kernel.kp if kp is None else np.asarray(kp, float)

    def _mass_parts(self, q):
        rz, Jv, Jw = body_jacobians(self.geom, q, self.coeffs)
        d = link_directions(q)  # (..., 5, 3)
        Ia, Ip = self.ka[:, None, None], self.kp[:, None, None]
        inertia = Ip * np.eye(3) + (Ia - Ip) * d[..., :, None] * d[..., None, :]
        Mv = np.einsum("...bji,...bjk->...bik", Jv, Jv)
        Mw = np.einsum("...bji,...bjl,...blk->...bik", Jw, inertia, Jw)
        return Mv + Mw, Jv

    def terms(self, q, qd):
        """(M, C, G): shapes (5, 4, 4), (5, 4, 4), (5, 4), unit mass per body."""
        q = np.asarray(q, float)
        qd = np.asarray(qd, float)
        batch = q + 1j * _H * np.vstack([np.zeros(4), _PITCH])  # q, then q + ih e_k
        Mc, Jv = self._mass_parts(batch)
        M = Mc[0].real
        D = np.zeros((4,) + M.shape)  # D[k] = dM/dq_k, D[0] = 0
        D[1:] = Mc[1:].imag / _H
        t1 = np.einsum("kbij,k->bij", D, qd)
        t2 = np.einsum("jbik,k->bij", D, qd)
        t3 = np.einsum("ibjk,k->bij", D, qd)
        C = 0.5 * (t1 + t2 - t3)
        G = self.g * Jv[0, :, 2, :].real  # dV/dq with V = m g z
        return M, C, G
