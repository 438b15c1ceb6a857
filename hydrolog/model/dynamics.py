"""Rigid-body dynamics of the arm in the paper's form (eq. 1, 3) and regressor form (eq. 6-7).

Every body's mass matrix, Coriolis matrix and gravity vector come from the one dynamics
kernel (:class:`hydrolog.model.kernel.Kernel`, docs/kernel.md) for a *unit* mass, so that
eq. 3 holds by construction:

    M(q) = sum_j m_j M_j(q) + m_t M_t(q),   C = sum_j m_j C_j + m_t C_t,   G likewise,

with M_t = Jp^T Jp and G_t = Jp^T g for the payload as a point mass (appendix A:
M11 = x^2).  Links are uniform solid rods (centroid at the middle, section 2.1), so their
inertia scales with their mass and the dynamics are linear in the link masses (eq. 6).
C is the Christoffel form, so that Mdot - 2C is skew-symmetric.

Every method takes one state (shape (4,)) or a batch (shape (N, 4)) and answers alike.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydrolog.model.kernel import THETA, Kernel, MassProperties, combine
from hydrolog.model.kinematics import LOAD, Geometry


@dataclass(frozen=True)
class Terms:
    """Unit-mass dynamic terms of every body at one state.

    M : ndarray, shape (5, 4, 4), kg m^2 per kg;  C : shape (5, 4, 4);  G : shape (5, 4), N m/kg.
    Body 4 is the payload (the ``_t`` terms of eq. 3).
    """

    M: np.ndarray
    C: np.ndarray
    G: np.ndarray


def _one(x, single):
    return x[0] if single else x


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
    layout = THETA

    #: names of the regressor columns, in the order of :meth:`regressor`
    @property
    def param_names(self) -> tuple[str, ...]:
        return self.layout.names

    def __init__(self, lengths, masses, radii, base_height, load_distance, gravity,
                 coulomb, viscous, offset):
        self.geom = Geometry(np.asarray(lengths, float), float(base_height), float(load_distance))
        self.masses = np.asarray(masses, float)
        self.radii = np.asarray(radii, float)
        self.g = float(gravity)
        self.coulomb = np.asarray(coulomb, float)
        self.viscous = np.asarray(viscous, float)
        self.offset = np.asarray(offset, float)
        #: the links as solid rods, the payload a point (per-unit-mass inertias of the kernel)
        self.mass_properties = MassProperties.rods(self.geom, self.masses, self.radii)
        self.kernel = Kernel(self.geom, self.g, self.mass_properties.ka, self.mass_properties.kp)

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
    def terms(self, q, qd) -> Terms:
        """M_b, C_b and G_b of every body (unit mass) at (q, qd), q, qd shape (4,)."""
        M, C, G = self.kernel.matrices(q, qd)
        return Terms(M=M[0], C=C[0], G=G[0])

    def _weights(self, load_mass):
        return np.append(self.masses, float(load_mass))

    # ------------------------------------------------------------ eq. 1 and 3
    def mass_matrix(self, q, load_mass=0.0):
        """M(q) = M_1(q) + M_t(q) m_t (eq. 3), shape (4, 4) (or (N, 4, 4)), kg m^2."""
        M, _, _ = self.kernel.matrices(q, np.zeros_like(np.asarray(q, float)))
        return _one(combine(self._weights(load_mass), M), np.ndim(q) == 1)

    def gravity(self, q, load_mass=0.0):
        """G(q) = G_1(q) + G_t(q) m_t (eq. 3), shape (4,) (or (N, 4)), N m."""
        z = np.zeros_like(np.asarray(q, float))
        cols = self.kernel.columns(q, z, z)
        return _one(combine(self._weights(load_mass), cols), np.ndim(q) == 1)

    def coriolis(self, q, qd, load_mass=0.0):
        """C(q, qd) = C_1 + C_t m_t (eq. 3), shape (4, 4) (or (N, 4, 4)), N m s/rad."""
        _, C, _ = self.kernel.matrices(q, qd)
        return _one(combine(self._weights(load_mass), C), np.ndim(q) == 1)

    def friction(self, qd):
        """Fc s(qd) + Fv qd + offset, shape (4,), N m (eq. 1 and the D1c of eq. 6)."""
        qd = np.asarray(qd, float)
        return self.coulomb * np.sign(qd) + self.viscous * qd + self.offset

    def inverse_dynamics(self, q, qd, qdd, load_mass=0.0, friction=True):
        """Joint torques of eq. 1, shape (4,) (or (N, 4)), N m.

        tau = M(q) qdd + C(q, qd) qd + G(q) [+ Fc s(qd) + Fv qd + offset if ``friction``].
        """
        tau = _one(combine(self._weights(load_mass), self.kernel.columns(q, qd, qdd)), np.ndim(q) == 1)
        return tau + self.friction(qd) if friction else tau

    def forward_dynamics(self, q, qd, tau, load_mass=0.0):
        """qdd = M^-1 (tau - C qd - G), shape (4,), rad/s^2 (no friction: add it to ``tau``)."""
        w = self._weights(load_mass)
        M, _, _ = self.kernel.matrices(q, qd)
        h = combine(w, self.kernel.columns(q, qd, np.zeros_like(np.asarray(qd, float))))
        qdd = np.linalg.solve(combine(w, M), (np.asarray(tau, float) - h)[..., None])[..., 0]
        return _one(qdd, np.ndim(q) == 1)

    # ------------------------------------------------------------ eq. 6-7
    def body_columns(self, q, qd, qdd, qd_c=None):
        """Unit-mass torques of every body, shape (5, 4) (or (N, 5, 4)): M_b qdd + C_b(q, qd) qd_c + G_b.

        ``qd_c`` (default ``qd``) is the velocity that C multiplies: eq. 13 uses C(q, qd) qd_eq.
        """
        return _one(self.kernel.columns(q, qd, qdd, qd_c), np.ndim(q) == 1)

    def regressor(self, q, qd, qdd, qd_c=None):
        """Y(q, qd, qdd) with tau = Y theta (eq. 7), shape (4, 17) (or (N, 4, 17)).

        Columns (:data:`hydrolog.model.kernel.THETA`): payload m_t, link masses m_1..m_4,
        Coulomb Fc_1..4 (s(qd)), viscous Fv_1..4 (qd), offsets off_1..4 (1).
        """
        single = np.ndim(q) == 1
        cols = self.kernel.columns(q, qd, qdd, qd_c)  # (N, 5, 4)
        qd = np.atleast_2d(np.asarray(qd, float))
        L = self.layout
        Y = np.zeros((cols.shape[0], self.n, L.size))
        Y[:, :, L.payload] = cols[:, LOAD]
        Y[:, :, L.link_masses] = np.swapaxes(cols[:, :LOAD], 1, 2)
        d = np.arange(self.n)
        Y[:, d, L.coulomb.start + d] = np.sign(qd)
        Y[:, d, L.viscous.start + d] = qd
        Y[:, d, L.offsets.start + d] = 1.0
        return _one(Y, single)

    def theta(self, load_mass=0.0):
        """The parameter vector that :meth:`regressor` multiplies, shape (17,) (layout THETA)."""
        L = self.layout
        th = np.empty(L.size)
        th[L.payload] = float(load_mass)
        th[L.link_masses] = self.masses
        th[L.coulomb] = self.coulomb
        th[L.viscous] = self.viscous
        th[L.offsets] = self.offset
        return th

    def load_column(self, q, qd, qdd):
        """The payload column of Y: Jp^T (Jp qdd + Jpdot qd + g e_z), shape (4,), N m/kg."""
        return self.body_columns(q, qd, qdd)[..., LOAD, :]
