"""The one dynamics kernel of the arm: M, C, G per body, the regressor columns of eq. 6-7 and
the payload split of eq. 3, in closed form and batched over samples (docs/kernel.md).

The yaw + three-pitch chain (hydrolog.model.kinematics) has, in the coordinates
``x = (q1, phi)`` with ``phi = T q[1:]`` the link elevations (T lower triangular ones), a
block-diagonal mass matrix per body b of unit mass:

    J1_b   = r_b^2 + kp_b + (ka_b - kp_b) sin^2 a_b                 (slew inertia)
    Mphi_b = c_b c_b^T o cos(phi_i - phi_j) + diag(kp_b [rod_b = i])   (pitch block)

with ``r_b = r0_b + sum_i c_bi cos phi_i`` the body's distance from the slew axis, ``a_b`` the
elevation of its rod (0 for link 1), ``ka, kp`` its inertia per unit mass about the rod axis and
across it (m^2; a solid rod: r^2/2 and (3 r^2 + L^2)/12).  Its Christoffel symbols (the C with
Mdot - 2C skew) are, with ``dJ1_i = dJ1/dphi_i``:

    C_00 = 1/2 dJ1 . phid,  C_0j = 1/2 dJ1_j q1d,  C_i0 = -1/2 dJ1_i q1d,
    C_ij = c_bi c_bj sin(phi_i - phi_j) phid_j                        (i, j pitch)

and ``G_i = g c_bi cos phi_i``.  The change to joint coordinates is linear (``x = Tf q``), so
``M_q = Tf^T M_x Tf``, ``C_q = Tf^T C_x Tf``, ``G_q = Tf^T G_x``.  Eq. 3 is the sum over bodies
weighted by their masses, the payload (body 4) being the ``_t`` part.

tests/model/test_kernel.py checks every output against the complex-step Christoffel form
(tests/model/complex_step.py) and, through it, against Pinocchio (tests/model/test_urdf.py).
The same closed form on floats, one state at a time, for the compiled closed loop (the plant,
the estimator's per-sample rows, DIARC) is :mod:`hydrolog.model.scalar`, its one scalar form.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydrolog.compiled import HAVE_NUMBA
from hydrolog.model import scalar
from hydrolog.model.kinematics import LOAD, Geometry

N_BODIES = 5
_TF = np.eye(4)
_TF[1:, 1:] = np.tril(np.ones((3, 3)))  # x = Tf q


@dataclass(frozen=True)
class ThetaLayout:
    """Where each group of eq. 6's parameters sits in the 17-vector theta (and the columns of
    the regressor Y of eq. 7): ``theta[layout.payload]`` is m_t, ``theta[layout.coulomb]`` the
    four Fc, and so on.

    payload : int (m_t, kg); link_masses, coulomb, viscous, offsets : slice of n entries each
    (kg; N m; N m s/rad; N m).
    """

    n: int = 4

    @property
    def payload(self) -> int:
        return 0

    @property
    def link_masses(self) -> slice:
        return slice(1, 1 + self.n)

    @property
    def coulomb(self) -> slice:
        return slice(1 + self.n, 1 + 2 * self.n)

    @property
    def viscous(self) -> slice:
        return slice(1 + 2 * self.n, 1 + 3 * self.n)

    @property
    def offsets(self) -> slice:
        return slice(1 + 3 * self.n, 1 + 4 * self.n)

    @property
    def size(self) -> int:
        return 1 + 4 * self.n

    @property
    def names(self) -> tuple[str, ...]:
        """Parameter names in order: m_t, m_1.., Fc_1.., Fv_1.., off_1.."""
        j = range(1, self.n + 1)
        return (("m_t",) + tuple(f"m_{i}" for i in j) + tuple(f"Fc_{i}" for i in j)
                + tuple(f"Fv_{i}" for i in j) + tuple(f"off_{i}" for i in j))

    def indices(self, group: str) -> list[int]:
        """The indices of a group named as in the estimator config: m_t, m, Fc, Fv, off."""
        sl = {"m_t": slice(0, 1), "m": self.link_masses, "Fc": self.coulomb, "Fv": self.viscous,
              "off": self.offsets}[group]
        return list(range(self.size))[sl]

    def diagonal(self, group: slice, joint=None):
        """(joint, column) index arrays of a per-joint group's diagonal block in Y (n, size)."""
        d = np.arange(self.n) if joint is None else np.asarray(joint)
        return d, group.start + d


#: the layout of the 4-joint arm
THETA = ThetaLayout()


@dataclass(frozen=True)
class MassProperties:
    """Mass properties of the 5 bodies (links 1..4, payload), arrays of shape (5,).

    m : kg;  ka, kp : m^2, inertia per unit mass about the rod axis and across it, at the
    centroid (the payload's: 2/5 R^2 for a sphere of radius R, 0 for a point).
    """

    m: np.ndarray
    ka: np.ndarray
    kp: np.ndarray

    @classmethod
    def rods(cls, geom: Geometry, link_masses, link_radii, inertia_scale=1.0, load_mass=0.0,
             payload_radius=0.0) -> "MassProperties":
        """Links as uniform solid rods (section 2.1), inertias times ``inertia_scale`` (4,)."""
        L = geom.lengths
        r = np.asarray(link_radii, float)
        s = np.broadcast_to(np.asarray(inertia_scale, float), (4,))
        kl = 0.4 * float(payload_radius) ** 2
        return cls(m=np.append(np.asarray(link_masses, float), float(load_mass)),
                   ka=np.append(s * r**2 / 2, kl), kp=np.append(s * (3 * r**2 + L**2) / 12, kl))

    def with_load(self, load_mass: float) -> "MassProperties":
        m = self.m.copy()
        m[LOAD] = float(load_mass)
        return MassProperties(m=m, ka=self.ka, kp=self.kp)


class Kernel:
    """Closed-form unit-mass dynamics of every body, batched over a leading sample axis.

    Parameters
    ----------
    geom : Geometry;  gravity : m/s^2
    ka, kp : array_like, shape (5,), m^2: inertia per unit mass of each body (see
        :class:`MassProperties`)
    """

    def __init__(self, geom: Geometry, gravity: float, ka, kp):
        self.geom = geom
        self.g = float(gravity)
        r0, c, _ = geom.coeffs
        self.r0 = np.asarray(r0, float)  # (5,), m
        self.c = np.asarray(c, float)  # (5, 3), m
        self.h = float(geom.base_height)
        self.ka = np.asarray(ka, float)
        self.kp = np.asarray(kp, float)
        link = geom.body_link  # body -> link 0..3; the rod's elevation is phi_{link-1}, none for link 1
        self.rod = np.zeros((N_BODIES, 3))  # rod[b, i] = 1 where body b's rod has elevation phi_i
        for b in range(N_BODIES):
            if link[b] >= 1:
                self.rod[b, link[b] - 1] = 1.0
        self.dk = (self.ka - self.kp)[:, None] * self.rod  # (5, 3): (ka - kp) on the rod's elevation
        self.kpr = self.kp[:, None] * self.rod  # (5, 3): kp on the rod's elevation
        #: the unit-mass bodies one by one as the one scalar form takes them (hydrolog.model.scalar.fold)
        self.kw = scalar.fold(self, np.eye(N_BODIES))

    # ------------------------------------------------------------ shared pieces
    def _pieces(self, q):
        q = np.atleast_2d(np.asarray(q, float))
        phi = np.cumsum(q[:, 1:], -1)  # (N, 3) elevations (kinematics.elevations)
        cp, sp = np.cos(phi), np.sin(phi)
        r = self.r0 + cp @ self.c.T  # (N, 5)
        sa = sp @ self.rod.T  # (N, 5) sin of each rod's elevation (0 for link 1)
        J1 = r * r + self.kp + (self.ka - self.kp) * sa * sa  # (N, 5)
        # dJ1/dphi_i = -2 r c_i sin phi_i + 2 (ka - kp) sin a cos a [rod = i]
        dJ1 = -2.0 * r[..., None] * self.c * sp[:, None, :] + 2.0 * self.dk * (sp * cp)[:, None, :]
        cos_ij = cp[:, :, None] * cp[:, None, :] + sp[:, :, None] * sp[:, None, :]  # (N, 3, 3)
        sin_ij = sp[:, :, None] * cp[:, None, :] - cp[:, :, None] * sp[:, None, :]
        return q, cp, J1, dJ1, cos_ij, sin_ij

    @staticmethod
    def _xdot(qd):
        qd = np.atleast_2d(np.asarray(qd, float))
        return qd[:, 0], np.cumsum(qd[:, 1:], -1)  # (N,), (N, 3)

    @staticmethod
    def _to_q(vx0, vphi):
        """Joint-space vector Tf^T v from x-space parts (..., ) and (..., 3)."""
        out = np.empty(vphi.shape[:-1] + (4,))
        out[..., 0] = vx0
        out[..., 3] = vphi[..., 2]  # T^T v: suffix sums
        out[..., 2] = vphi[..., 1] + vphi[..., 2]
        out[..., 1] = vphi[..., 0] + out[..., 2]
        return out

    # ------------------------------------------------------------ eq. 1, 3
    def matrices(self, q, qd):
        """Unit-mass M_b, C_b(q, qd) and G_b of every body.

        Parameters
        ----------
        q, qd : ndarray, shape (N, 4) or (4,), rad and rad/s

        Returns
        -------
        M : ndarray, shape (N, 5, 4, 4), kg m^2 per kg;  C : shape (N, 5, 4, 4), kg m^2/s per kg;
        G : shape (N, 5, 4), N m per kg
        """
        q, cp, J1, dJ1, cos_ij, sin_ij = self._pieces(q)
        w1, phid = self._xdot(qd)
        N = q.shape[0]
        cc = self.c[:, :, None] * self.c[:, None, :]  # (5, 3, 3)
        Mx = np.zeros((N, N_BODIES, 4, 4))
        Mx[..., 0, 0] = J1
        Mx[..., 1:, 1:] = cc * cos_ij[:, None]
        Mx[..., 1:, 1:] += self.kpr[:, :, None] * np.eye(3)
        Cx = np.zeros((N, N_BODIES, 4, 4))
        Cx[..., 0, 0] = 0.5 * np.einsum("nbi,ni->nb", dJ1, phid)
        half = 0.5 * dJ1 * w1[:, None, None]
        Cx[..., 0, 1:] = half
        Cx[..., 1:, 0] = -half
        Cx[..., 1:, 1:] = cc * (sin_ij * phid[:, None, :])[:, None]
        Gx = self.g * self.c * cp[:, None, :]  # (N, 5, 3)
        M = _TF.T @ Mx @ _TF
        C = _TF.T @ Cx @ _TF
        G = self._to_q(np.zeros((N, N_BODIES)), Gx)
        return M, C, G

    def columns(self, q, qd, qdd, qd_c=None):
        """Unit-mass torque of every body, M_b qdd + C_b(q, qd) qd_c + G_b (eq. 7's body columns).

        q, qd, qdd, qd_c : shape (N, 4) or (4,) (``qd_c`` defaults to ``qd``; eq. 13 uses
        C(q, qd) qd_eq).  Returns ndarray, shape (N, 5, 4), N m per kg.
        """
        q, cp, J1, dJ1, cos_ij, sin_ij = self._pieces(q)
        w1, phid = self._xdot(qd)
        a1, phidd = self._xdot(qdd)
        v1, phidc = (w1, phid) if qd_c is None else self._xdot(qd_c)
        c = self.c
        # x-space: col_0 = J1 a1 + 1/2 (dJ1.phid) v1 + 1/2 (dJ1.phidc) w1
        col0 = (J1 * a1[:, None] + 0.5 * np.einsum("nbi,ni->nb", dJ1, phid) * v1[:, None]
                + 0.5 * np.einsum("nbi,ni->nb", dJ1, phidc) * w1[:, None])
        # col_i = c_i sum_j c_j (cos_ij phidd_j + sin_ij phid_j phidc_j) + kp phidd_i - 1/2 dJ1_i w1 v1 + g c_i cos phi_i
        inner = cos_ij * phidd[:, None, :] + sin_ij * (phid * phidc)[:, None, :]  # (N, 3, 3)
        s = np.einsum("bj,nij->nbi", c, inner)  # (N, 5, 3)
        colp = (c * s + self.kpr * phidd[:, None, :] - 0.5 * dJ1 * (w1 * v1)[:, None, None]
                + self.g * c * cp[:, None, :])
        return self._to_q(col0, colp)

    def momenta(self, q, qd):
        """Unit-mass momentum p_b = M_b qd, k_b = C_b^T qd = dT_b/dq and G_b of every body
        (the filtered regressor of eq. 32, hydrolog.estimation.regressor).

        q, qd : shape (N, 4) or (4,).  Returns p, k, G : ndarray, shape (N, 5, 4) each
        (kg m^2/s, N m, N m per kg).
        """
        q, cp, J1, dJ1, cos_ij, sin_ij = self._pieces(q)
        w1, phid = self._xdot(qd)
        c = self.c
        p0 = J1 * w1[:, None]
        pp = c * np.einsum("bj,nij->nbi", c, cos_ij * phid[:, None, :]) + self.kpr * phid[:, None, :]
        # dT/dphi_i = 1/2 dJ1_i w1^2 - phid_i c_i sum_j c_j sin_ij phid_j; dT/dq1 = 0 (slew is cyclic)
        kp_ = (0.5 * dJ1 * (w1 * w1)[:, None, None]
               - phid[:, None, :] * c * np.einsum("bj,nij->nbi", c, sin_ij * phid[:, None, :]))
        N = q.shape[0]
        zero = np.zeros((N, N_BODIES))
        Gx = self.g * c * cp[:, None, :]
        return self._to_q(p0, pp), self._to_q(zero, kp_), self._to_q(zero, Gx)

    def momentum_and_force(self, q, qd, p=None, f=None):
        """p_b = M_b qd and f_b = G_b - k_b of every body, the two parts of eq. 32's body column
        (the first differentiated, both filtered), in one compiled loop over the samples
        (:func:`hydrolog.model.scalar.momentum_force_rows`, numpy's :meth:`momenta` without numba;
        tests/model/test_scalar.py checks the loop against it).

        q, qd : (N, 4) rad, rad/s.  p, f : optional (N, 20) outputs (views allowed), entry
        4 b + i for body b, joint i; new arrays by default.  Returns p, f (kg m^2/s and N m per kg).
        """
        q = np.atleast_2d(np.asarray(q, float))
        qd = np.atleast_2d(np.asarray(qd, float))
        N = q.shape[0]
        p = np.empty((N, 4 * N_BODIES)) if p is None else p
        f = np.empty((N, 4 * N_BODIES)) if f is None else f
        if HAVE_NUMBA:
            scalar.momentum_force_rows(self.kw, q, qd, p, f)
        else:  # the plain loops would cost ~100 us a sample: numpy's form instead
            pm, k, G = self.momenta(q, qd)
            p[:] = pm.reshape(N, -1)
            f[:] = (G - k).reshape(N, -1)
        return p, f


def combine(weights, X):
    """Eq. 3: sum_b m_b X_b over the body axis (axis 1) of a kernel output, weights shape (5,)."""
    return np.tensordot(X, np.asarray(weights, float), axes=([1], [0]))


def payload_split(link_masses, X):
    """Eq. 3's split of a kernel output X (N, 5, ...): the links' part sum_j m_j X_j (the ``_1``
    terms) and the payload's unit-mass part X_t; X = links + m_t X_t."""
    w = np.append(np.asarray(link_masses, float), 0.0)
    return combine(w, X), X[:, LOAD]
