"""Rigid-body dynamics of the arm in the paper's form (eq. 1, 3) and regressor form (eq. 6-7).

Every body's mass matrix, Coriolis matrix and gravity vector are computed for a *unit* mass,
so that eq. 3 holds by construction:

    M(q) = sum_j m_j M_j(q) + m_t M_t(q),   C = sum_j m_j C_j + m_t C_t,   G likewise,

with M_t = Jp^T Jp and G_t = Jp^T g for the payload as a point mass (appendix A:
M11 = x^2).  Links are uniform solid rods (centroid at the middle, section 2.1), so their
inertia scales with their mass and the dynamics are linear in the link masses (eq. 6).

C is built from the Christoffel symbols of M, whose derivatives are taken by complex
step (exact to rounding), so that Mdot - 2C is skew-symmetric.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydrolog.model.kinematics import LOAD, Geometry, body_jacobians, link_directions

_H = 1e-30  # complex-step size: derivatives exact to rounding
_PITCH = np.eye(4)[1:]  # M does not depend on q1 (slew symmetry)


@dataclass(frozen=True)
class Terms:
    """Unit-mass dynamic terms of every body at one state.

    M : ndarray, shape (5, 4, 4), kg m^2 per kg;  C : shape (5, 4, 4);  G : shape (5, 4), N m/kg.
    Body 4 is the payload (the ``_t`` terms of eq. 3).
    """

    M: np.ndarray
    C: np.ndarray
    G: np.ndarray


class Arm:
    """The 4-DOF arm's rigid-body model.

    Parameters
    ----------
    lengths, masses, radii : array_like, shape (4,), m, kg, m
    base_height, load_distance : float, m
    gravity : float, m/s^2
    coulomb, viscous, offset : array_like, shape (4,): Fc (N m), Fv (N m s/rad), torque offset (N m)
    """

    n = 4
    #: names of the regressor columns, in the order of :meth:`regressor`
    @property
    def param_names(self) -> tuple[str, ...]:
        n = range(1, self.n + 1)
        return (("m_t",) + tuple(f"m_{i}" for i in n) + tuple(f"Fc_{i}" for i in n)
                + tuple(f"Fv_{i}" for i in n) + tuple(f"off_{i}" for i in n))

    def __init__(self, lengths, masses, radii, base_height, load_distance, gravity,
                 coulomb, viscous, offset):
        self.geom = Geometry(np.asarray(lengths, float), float(base_height), float(load_distance))
        self.masses = np.asarray(masses, float)
        self.radii = np.asarray(radii, float)
        self.g = float(gravity)
        self.coulomb = np.asarray(coulomb, float)
        self.viscous = np.asarray(viscous, float)
        self.offset = np.asarray(offset, float)
        L, r = self.geom.lengths, self.radii
        # unit-mass principal inertias of solid rods about their centroid; the payload is a point
        self._Ia = np.append(r**2 / 2, 0.0)
        self._Ip = np.append((3 * r**2 + L**2) / 12, 0.0)
        self._coeffs = self.geom.coeffs

    @classmethod
    def from_rig(cls, rig) -> "Arm":
        js = rig.joints
        return cls(
            lengths=[j.link.length for j in js], masses=[j.link.mass for j in js],
            radii=[j.link.radius for j in js], base_height=rig.base_height,
            load_distance=rig.load_distance, gravity=rig.gravity,
            coulomb=[j.friction.coulomb for j in js], viscous=[j.friction.viscous for j in js],
            offset=[j.friction.offset for j in js],
        )

    # ------------------------------------------------------------ unit-mass terms
    def _mass_parts(self, q):
        """Unit-mass M_b(q) for every body, shape (..., 5, 4, 4); complex q allowed."""
        rz, Jv, Jw = body_jacobians(self.geom, q, self._coeffs)
        d = link_directions(q)  # (..., 5, 3)
        Ia, Ip = self._Ia[:, None, None], self._Ip[:, None, None]
        inertia = Ip * np.eye(3) + (Ia - Ip) * d[..., :, None] * d[..., None, :]
        Mv = np.einsum("...bji,...bjk->...bik", Jv, Jv)
        Mw = np.einsum("...bji,...bjl,...blk->...bik", Jw, inertia, Jw)
        return Mv + Mw, Jv

    def terms(self, q, qd) -> Terms:
        """M_b, C_b and G_b of every body (unit mass) at (q, qd).

        q, qd : ndarray, shape (4,), rad and rad/s
        """
        q = np.asarray(q, float)
        qd = np.asarray(qd, float)
        batch = q + 1j * _H * np.vstack([np.zeros(4), _PITCH])  # (4, 4): q, then q + ih e_k
        Mc, Jv = self._mass_parts(batch)
        M = Mc[0].real
        D = np.zeros((4,) + M.shape)  # D[k] = dM/dq_k, D[0] = 0
        D[1:] = Mc[1:].imag / _H
        # Christoffel symbols of the first kind: C_ij = 1/2 sum_k (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) qd_k
        t1 = np.einsum("kbij,k->bij", D, qd)
        t2 = np.einsum("jbik,k->bij", D, qd)
        t3 = np.einsum("ibjk,k->bij", D, qd)
        C = 0.5 * (t1 + t2 - t3)
        G = self.g * Jv[0, :, 2, :].real  # dV/dq with V = m g z
        return Terms(M=M, C=C, G=G)

    def _weights(self, load_mass):
        return np.append(self.masses, float(load_mass))

    # ------------------------------------------------------------ eq. 1 and 3
    def mass_matrix(self, q, load_mass=0.0):
        """M(q) = M_1(q) + M_t(q) m_t (eq. 3), shape (4, 4), kg m^2."""
        Mb, _ = self._mass_parts(np.asarray(q, float))
        return np.einsum("b,bij->ij", self._weights(load_mass), Mb)

    def gravity(self, q, load_mass=0.0):
        """G(q) = G_1(q) + G_t(q) m_t (eq. 3), shape (4,), N m."""
        _, Jv, _ = body_jacobians(self.geom, np.asarray(q, float), self._coeffs)
        return self.g * self._weights(load_mass) @ Jv[:, 2, :]

    def coriolis(self, q, qd, load_mass=0.0):
        """C(q, qd) = C_1 + C_t m_t (eq. 3), shape (4, 4), N m s/rad."""
        return np.einsum("b,bij->ij", self._weights(load_mass), self.terms(q, qd).C)

    def friction(self, qd):
        """Fc s(qd) + Fv qd + offset, shape (4,), N m (eq. 1 and the D1c of eq. 6)."""
        qd = np.asarray(qd, float)
        return self.coulomb * np.sign(qd) + self.viscous * qd + self.offset

    def inverse_dynamics(self, q, qd, qdd, load_mass=0.0, friction=True):
        """Joint torques of eq. 1, shape (4,), N m.

        tau = M(q) qdd + C(q, qd) qd + G(q) [+ Fc s(qd) + Fv qd + offset if ``friction``].
        """
        T = self.terms(q, qd)
        w = self._weights(load_mass)
        tau = np.einsum("b,bij,j->i", w, T.M, qdd) + np.einsum("b,bij,j->i", w, T.C, qd) + w @ T.G
        return tau + self.friction(qd) if friction else tau

    def forward_dynamics(self, q, qd, tau, load_mass=0.0):
        """qdd = M^-1 (tau - C qd - G), shape (4,), rad/s^2 (no friction: add it to ``tau``)."""
        T = self.terms(q, qd)
        w = self._weights(load_mass)
        M = np.einsum("b,bij->ij", w, T.M)
        h = np.einsum("b,bij,j->i", w, T.C, qd) + w @ T.G
        return np.linalg.solve(M, tau - h)

    # ------------------------------------------------------------ eq. 6-7
    def body_columns(self, q, qd, qdd, qd_c=None):
        """Unit-mass torques of every body, shape (5, 4): M_b qdd + C_b(q, qd) qd_c + G_b.

        ``qd_c`` (default ``qd``) is the velocity that C multiplies: eq. 13 uses C(q, qd) qd_eq.
        """
        T = self.terms(q, qd)
        qd_c = qd if qd_c is None else qd_c
        return (np.einsum("bij,j->bi", T.M, qdd) + np.einsum("bij,j->bi", T.C, qd_c) + T.G)

    def regressor(self, q, qd, qdd, qd_c=None):
        """Y(q, qd, qdd) with tau = Y theta (eq. 7), shape (4, 17).

        Columns: payload m_t, link masses m_1..m_4, Coulomb Fc_1..4 (s(qd)), viscous
        Fv_1..4 (qd), offsets off_1..4 (1).  See :attr:`param_names` and :meth:`theta`.
        """
        cols = self.body_columns(q, qd, qdd, qd_c)
        qd = np.asarray(qd, float)
        return np.hstack([cols[LOAD][:, None], cols[:LOAD].T, np.diag(np.sign(qd)),
                          np.diag(qd), np.eye(self.n)])

    def theta(self, load_mass=0.0):
        """The parameter vector that :meth:`regressor` multiplies, shape (17,)."""
        return np.concatenate([[float(load_mass)], self.masses, self.coulomb, self.viscous, self.offset])

    def load_column(self, q, qd, qdd):
        """The payload column of Y: Jp^T (Jp qdd + Jpdot qd + g e_z), shape (4,), N m/kg."""
        return self.body_columns(q, qd, qdd)[LOAD]
