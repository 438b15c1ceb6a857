"""Actuator geometry: cylinder length l(q), mu(q) = dl/dq and the joint torque of eq. 2.

All functions are vectorised over the n joints: ``q : ndarray, shape (n,), rad``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from hydrolog.compiled import jitable
from hydrolog.model.hydraulics import chamber_volumes


#: the parameters of :func:`cylinder_geometry` after ``q``, in its order
GEOMETRY_ARGS = ("rotary", "phi0", "ab", "ab2", "two_ab", "lever", "x_rot0", "l_retracted")


@jitable
def cylinder_geometry(q, rotary, phi0, ab, ab2, two_ab, lever, x_rot0, l_retracted):
    """Moment arm mu(q) = dl/dq (m/rad) and piston position x(q) = l(q) - l_retracted (m).

    Cylinder: law of cosines on the mount triangle, ``l = sqrt(a^2 + b^2 - 2 a b cos(q + phi0))``,
    ``mu = a b sin(q + phi0) / l``; rotary: the equivalent cylinder ``x = stroke/2 + lever q``
    (piston centred at q = 0), ``mu = lever``.  ``ab, ab2, two_ab`` are a b, a^2 + b^2, 2 a b
    (a rotary actuator carries a dummy triangle so that no NaN appears: see ActuatorSet).
    ``rotary`` is 1 or 0 (or bool).  Elementwise on arrays and on floats (the plant's compiled
    substep calls it on floats; the select ``rot a + (1 - rot) b`` is exact and compiles to a float).
    """
    psi = q + phi0
    l_cyl = np.sqrt(ab2 - two_ab * np.cos(psi))
    cyl = 1 - rotary
    return (rotary * lever + cyl * (ab * np.sin(psi) / l_cyl),
            rotary * (x_rot0 + lever * q) + cyl * (l_cyl - l_retracted))


@dataclass(frozen=True)
class ActuatorSet:
    """The n actuators of a rig as arrays of shape (n,).

    Attributes
    ----------
    rotary : bool array; a, b, phi0 : m, m, rad (triangle mount); lever : m/rad (rotary)
    area_a, area_b : m^2, cap-side and rod-side piston areas
    stroke, l_retracted : m; dead_a, dead_b : m^3; leakage : m^3/(s Pa)
    """

    rotary: np.ndarray
    a: np.ndarray
    b: np.ndarray
    phi0: np.ndarray
    lever: np.ndarray
    area_a: np.ndarray
    area_b: np.ndarray
    stroke: np.ndarray
    l_retracted: np.ndarray
    dead_a: np.ndarray
    dead_b: np.ndarray
    leakage: np.ndarray

    # the mount triangle as cylinder_geometry takes it (a dummy a = 1, b = 0.5 for rotary actuators)
    @cached_property
    def ab(self):
        return np.where(self.rotary, 0.5, self.a * self.b)

    @cached_property
    def ab2(self):
        return np.where(self.rotary, 1.25, self.a**2 + self.b**2)

    @cached_property
    def two_ab(self):
        return np.where(self.rotary, 1.0, 2 * self.a * self.b)

    @cached_property
    def rotary_f(self):
        """``rotary`` as 1.0 / 0.0."""
        return self.rotary.astype(float)

    @cached_property
    def x_rot0(self):
        """Piston position of a rotary actuator at q = 0 (centred), m."""
        return self.stroke / 2

    def geometry_args(self) -> dict:
        """:func:`cylinder_geometry`'s parameters after ``q`` (names :data:`GEOMETRY_ARGS`), each
        shape (n,): what the compiled paths pack beside their other per-joint rows."""
        return {"rotary": self.rotary_f, "phi0": self.phi0, "ab": self.ab, "ab2": self.ab2,
                "two_ab": self.two_ab, "lever": self.lever, "x_rot0": self.x_rot0,
                "l_retracted": self.l_retracted}

    def geometry(self, q):
        """(mu(q), x(q)), m/rad and m, each shape of ``q`` (..., n): :func:`cylinder_geometry`."""
        return cylinder_geometry(np.asarray(q, float), **self.geometry_args())

    @classmethod
    def from_rig(cls, rig) -> "ActuatorSet":
        acts = [j.actuator for j in rig.joints]
        arr = lambda f: np.array([f(x) for x in acts], dtype=float)  # noqa: E731
        return cls(
            rotary=np.array([x.kind == "rotary" for x in acts]),
            a=arr(lambda x: x.a),
            b=arr(lambda x: x.b),
            phi0=arr(lambda x: x.phi0),
            lever=arr(lambda x: x.lever),
            area_a=arr(lambda x: np.pi * x.bore**2 / 4),
            area_b=arr(lambda x: np.pi * (x.bore**2 - x.rod**2) / 4),
            stroke=arr(lambda x: x.stroke),
            l_retracted=arr(lambda x: x.l_retracted),
            dead_a=arr(lambda x: x.dead_volume_a),
            dead_b=arr(lambda x: x.dead_volume_b),
            leakage=arr(lambda x: x.leakage),
        )

    def length(self, q):
        """Pin-to-pin length l(q), m, shape (n,) (see :func:`cylinder_geometry`)."""
        return self.geometry(q)[1] + self.l_retracted

    def mu(self, q):
        """mu(q) = dl/dq, m/rad, shape (n,) (eq. 2: tau = mu F_L)."""
        return self.geometry(q)[0]

    def dmu_dq(self, q):
        """d mu / dq, m/rad^2, shape (n,) (needed for dF_Ld/dq in eq. 19)."""
        q = np.asarray(q)
        psi = q + self.phi0
        ab = self.a * self.b
        l = np.sqrt(np.abs(self.a**2 + self.b**2 - 2 * ab * np.cos(psi)))
        l = np.where(l > 0, l, 1.0)
        mu = ab * np.sin(psi) / l
        d = ab * np.cos(psi) / l - mu**2 / l
        return np.where(self.rotary, 0.0, d)

    def piston_position(self, q):
        """Piston travel x = l(q) - l_retracted, m, shape (n,); 0 is the retracted end stop."""
        return self.geometry(q)[1]

    def chamber_volumes(self, x):
        """Chamber volumes (V_a, V_b), m^3, for piston positions ``x`` (m)."""
        return chamber_volumes(x, self.dead_a, self.dead_b, self.area_a, self.area_b, self.stroke)

    def force(self, pa, pb):
        """Cylinder force F_L = pa A_a - pb A_b, N (eq. 2)."""
        return pa * self.area_a - pb * self.area_b

    def torque(self, q, pa, pb):
        """Joint torque tau = mu(q) F_L, N m, shape (n,) (eq. 2)."""
        return self.mu(q) * self.force(pa, pb)
