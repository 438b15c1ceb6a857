"""Actuator geometry: cylinder length l(q), mu(q) = dl/dq and the joint torque of eq. 2.

All functions are vectorised over the n joints: ``q : ndarray, shape (n,), rad``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
        """Pin-to-pin length l(q), m, shape (n,).

        Cylinder: law of cosines on the mount triangle; rotary: the equivalent
        cylinder ``l = l_retracted + stroke/2 + lever q`` (piston centred at q = 0).
        """
        q = np.asarray(q)
        psi = q + self.phi0
        l_cyl = np.sqrt(np.abs(self.a**2 + self.b**2 - 2 * self.a * self.b * np.cos(psi)))
        l_rot = self.l_retracted + self.stroke / 2 + self.lever * q
        return np.where(self.rotary, l_rot, l_cyl)

    def mu(self, q):
        """mu(q) = dl/dq, m/rad, shape (n,) (eq. 2: tau = mu F_L)."""
        q = np.asarray(q)
        psi = q + self.phi0
        l_cyl = np.sqrt(np.abs(self.a**2 + self.b**2 - 2 * self.a * self.b * np.cos(psi)))
        mu_cyl = self.a * self.b * np.sin(psi) / np.where(l_cyl > 0, l_cyl, 1.0)
        return np.where(self.rotary, self.lever, mu_cyl)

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
        return self.length(q) - self.l_retracted

    def chamber_volumes(self, x):
        """Chamber volumes (V_a, V_b), m^3, for piston positions ``x`` (m)."""
        return self.dead_a + self.area_a * x, self.dead_b + self.area_b * (self.stroke - x)

    def force(self, pa, pb):
        """Cylinder force F_L = pa A_a - pb A_b, N (eq. 2)."""
        return pa * self.area_a - pb * self.area_b

    def torque(self, q, pa, pb):
        """Joint torque tau = mu(q) F_L, N m, shape (n,) (eq. 2)."""
        return self.mu(q) * self.force(pa, pb)
