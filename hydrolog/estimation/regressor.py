"""Unfiltered ingredients of the filtered regressor (eq. 7, 30-32), vectorised over samples.

The filter of eq. 31 is applied to the regressor without any raw acceleration by the
standard trick of the adaptive-control literature (Slotine and Li; Middleton and Goodwin):
for body b with unit-mass kinetic energy ``T_b(q, qd) = 1/2 qd^T M_b(q) qd``,

    M_b qdd + C_b qd = d/dt(M_b qd) - C_b^T qd,      C_b^T qd = dT_b/dq,

(because Mdot_b = C_b + C_b^T), so the body's column of eq. 7 is

    Y_b = d/dt[p_b] - k_b + G_b,    p_b = dT_b/dqd = M_b qd,    k_b = dT_b/dq.

This module gives ``p_b``, ``k_b`` and ``G_b`` in closed form for the yaw + three-pitch arm
(hydrolog.model.kinematics): a body at radial distance r and height z in the turning plane,
its rod along elevation a, has

    T_b = 1/2 (rdot^2 + zdot^2 + r^2 q1dot^2) + 1/2 (Ip (q1dot^2 + phidot^2) + (Ia - Ip) q1dot^2 sin^2 a),

with the unit-mass rod inertias Ia (axial) and Ip (transverse) of the rig model.  It is the
same model as :meth:`hydrolog.model.dynamics.Arm.terms` (a test checks it to 1e-12), but
elementwise over a leading sample axis, so that a 1 h log costs milliseconds instead of the
100 us per sample of the per-state complex-step path.
"""

from __future__ import annotations

import numpy as np

from hydrolog.model.kinematics import elevations


class BodyTerms:
    """Closed-form unit-mass momenta, energy gradients and gravity columns of every body.

    Parameters
    ----------
    arm : hydrolog.model.dynamics.Arm
    """

    def __init__(self, arm):
        self.g = float(arm.g)
        r0, c, mask = arm.geom.coeffs
        self.r0 = np.asarray(r0, float)  # (5,), m
        self.c = np.asarray(c, float)  # (5, 3), m
        self.mask = np.asarray(mask, float)  # (5, 3)
        self.h = float(arm.geom.base_height)
        self.Ia = np.asarray(arm._Ia, float)  # (5,), m^2: unit-mass axial inertia
        self.Ip = np.asarray(arm._Ip, float)  # (5,), m^2: unit-mass transverse inertia
        # elevation of each body's rod: link 1 horizontal (0), links 2-4 phi_2..phi_4, payload phi_4
        self.link_phi = np.array([-1, 0, 1, 2, 2])

    def compute(self, q, qd):
        """p_b = M_b qd, k_b = C_b^T qd = dT_b/dq and G_b for every body.

        Parameters
        ----------
        q, qd : ndarray, shape (N, 4), rad and rad/s

        Returns
        -------
        p : ndarray, shape (N, 5, 4), kg m^2/s per kg (generalised momentum per unit mass)
        k : ndarray, shape (N, 5, 4), N m per kg
        G : ndarray, shape (N, 5, 4), N m per kg (gravity column of eq. 3)
        """
        q = np.atleast_2d(np.asarray(q, float))
        qd = np.atleast_2d(np.asarray(qd, float))
        N = q.shape[0]
        phi = elevations(q)  # (N, 3)
        cs = self.c * np.cos(phi)[:, None, :]  # (N, 5, 3)
        sn = self.c * np.sin(phi)[:, None, :]
        r = self.r0 + cs.sum(-1)  # (N, 5)
        # dr/dq_{j+1} = -sum_{i>=j} c_i sin phi_i ; dz/dq_{j+1} = sum_{i>=j} c_i cos phi_i
        dr = -np.flip(np.cumsum(np.flip(sn, -1), -1), -1)  # (N, 5, 3)
        dz = np.flip(np.cumsum(np.flip(cs, -1), -1), -1)
        w1 = qd[:, 0][:, None]  # (N, 1) slew rate
        qp = qd[:, None, 1:]  # (N, 1, 3) pitch rates
        vr = (dr * qp).sum(-1)  # (N, 5) rdot
        vz = (dz * qp).sum(-1)  # zdot
        phid = (self.mask * qp).sum(-1)  # (N, 5) pitch rate of the body's rod
        has_a = self.link_phi >= 0
        a = np.where(has_a, phi[:, np.clip(self.link_phi, 0, 2)], 0.0)  # (N, 5)
        sa, ca = np.sin(a), np.cos(a)
        dI = self.Ia - self.Ip
        p = np.empty((N, 5, 4))
        p[..., 0] = (r**2 + self.Ip + dI * sa**2) * w1
        p[..., 1:] = vr[..., None] * dr + vz[..., None] * dz + (self.Ip * phid)[..., None] * self.mask
        k = np.zeros((N, 5, 4))
        # d dr_j / dq_{k+1} = -dz_{max(j,k)},  d dz_j / dq_{k+1} = dr_{max(j,k)}
        # sum_j dz_{max(j,k)} qp_j = dz_k (qp_0 + .. + qp_k) + sum_{j>k} dz_j qp_j
        Q = np.cumsum(qp, -1)  # (N, 1, 3)
        tz = dz * qp  # (N, 5, 3)
        tr = dr * qp
        dvr = np.empty_like(dz)
        dvz = np.empty_like(dz)
        dvr[..., 2] = -dz[..., 2] * Q[..., 2]
        dvr[..., 1] = -(dz[..., 1] * Q[..., 1] + tz[..., 2])
        dvr[..., 0] = -(dz[..., 0] * Q[..., 0] + tz[..., 1] + tz[..., 2])
        dvz[..., 2] = dr[..., 2] * Q[..., 2]
        dvz[..., 1] = dr[..., 1] * Q[..., 1] + tr[..., 2]
        dvz[..., 0] = dr[..., 0] * Q[..., 0] + tr[..., 1] + tr[..., 2]
        w2 = (w1**2)[..., None]
        k[..., 1:] = (r[..., None] * dr * w2 + vr[..., None] * dvr + vz[..., None] * dvz
                      + (dI * sa * ca)[..., None] * w2 * self.mask)
        G = np.zeros((N, 5, 4))
        G[..., 1:] = self.g * dz  # dV/dq with V = g z
        return p, k, G
