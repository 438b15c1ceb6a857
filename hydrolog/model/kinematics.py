"""Kinematics of the yaw + three-pitch arm (paper Fig. 1, appendix A).

Joint 1 turns about the vertical axis; joints 2-4 pitch in the vertical plane that joint 1
turns.  Link 1 is the horizontal offset ``L1`` from the slew axis to joint 2 at height
``h``; link k (k = 2..4) leaves joint k at elevation ``phi_k = q2 + ... + qk``.  Quantities
are first expressed in the turning basis (e_r, e_t, e_z) = (radial, tangential, up); the
world frame has z up and x along e_r at q1 = 0.

Bodies are indexed b = 0..3 for links 1..4 and b = 4 for the payload point.
Everything here accepts a leading batch axis and complex input (the complex-step oracle of the
dynamics kernel, tests/model/complex_step.py, differentiates these Jacobians).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

N_JOINTS = 4
LOAD = 4  # body index of the payload point


@dataclass(frozen=True)
class Geometry:
    """Where each body sits on the chain.

    lengths : ndarray, shape (4,), m;  base_height : m;  load_distance : m
    """

    lengths: np.ndarray
    base_height: float
    load_distance: float

    @property
    def body_link(self) -> np.ndarray:
        """Link (0-based) each body is fixed to, shape (5,)."""
        return np.array([0, 1, 2, 3, 3])

    @property
    def body_offset(self) -> np.ndarray:
        """Distance of each body from its link's joint along the link, m, shape (5,)."""
        L = self.lengths
        return np.array([L[0] / 2, L[1] / 2, L[2] / 2, L[3] / 2, self.load_distance])

    @property
    def coeffs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(r0, c, mask): r = r0 + sum_i c_i cos(phi_i), z = h + sum_i c_i sin(phi_i);
        mask[b, j] is 1 where pitch joint j moves body b.  c, mask : shape (5, 3)."""
        L = self.lengths
        k, s = self.body_link, self.body_offset
        c = np.zeros((5, 3))
        mask = np.zeros((5, 3))
        r0 = np.where(k == 0, s, L[0])
        for b in range(5):
            for i in range(1, k[b]):
                c[b, i - 1] = L[i]
            if k[b] >= 1:
                c[b, k[b] - 1] = s[b]
                mask[b, : k[b]] = 1.0
        return r0, c, mask


def elevations(q):
    """phi_k = q2 + ... + qk for k = 2..4, shape (..., 3), rad."""
    return np.cumsum(np.asarray(q)[..., 1:], axis=-1)


def body_jacobians(geom: Geometry, q, coeffs=None):
    """Positions and Jacobians of every body in the turning basis.

    Parameters
    ----------
    q : ndarray, shape (..., 4), rad (complex allowed)

    Returns
    -------
    rz : ndarray, shape (..., 5, 2): radial distance from the slew axis and height, m
    Jv : ndarray, shape (..., 5, 3, 4): linear-velocity Jacobians in (e_r, e_t, e_z), m/rad
    Jw : ndarray, shape (..., 5, 3, 4): angular-velocity Jacobians, 1
    """
    r0, c, mask = coeffs if coeffs is not None else geom.coeffs
    q = np.asarray(q)
    phi = elevations(q)[..., None, :]  # (..., 1, 3)
    cs, sn = c * np.cos(phi), c * np.sin(phi)  # (..., 5, 3)
    r = r0 + cs.sum(-1)
    z = geom.base_height + sn.sum(-1)
    # d r / d q_j = -sum_{i >= j} c_i sin(phi_i): a reversed cumulative sum
    dr = -np.flip(np.cumsum(np.flip(sn, -1), -1), -1)
    dz = np.flip(np.cumsum(np.flip(cs, -1), -1), -1)
    shape = q.shape[:-1] + (5, 3, 4)
    Jv = np.zeros(shape, dtype=np.result_type(q, float))
    Jv[..., 1, 0] = r  # slewing moves every body tangentially by r
    Jv[..., 0, 1:] = dr
    Jv[..., 2, 1:] = dz
    Jw = np.zeros(shape)
    Jw[..., 2, 0] = 1.0
    Jw[..., 1, 1:] = -mask  # pitch axes are -e_t, so that q > 0 lifts
    return np.stack([r, z], -1), Jv, Jw


def link_directions(q):
    """Unit vector of each body's link in the turning basis, shape (..., 5, 3)."""
    q = np.asarray(q)
    phi = elevations(q)
    zero = np.zeros(q.shape[:-1] + (1,), dtype=phi.dtype)
    ang = np.concatenate([zero, phi, phi[..., -1:]], -1)  # link 1 is horizontal
    return np.stack([np.cos(ang), np.zeros_like(ang), np.sin(ang)], -1)


def to_world(q, v):
    """Turn vectors ``v`` of shape (..., [k,] 3) from the turning basis into the world frame."""
    q1 = np.asarray(q)[..., 0]
    extra = np.ndim(v) - 1 - np.ndim(q1)
    c = np.cos(q1).reshape(np.shape(q1) + (1,) * extra)
    s = np.sin(q1).reshape(np.shape(q1) + (1,) * extra)
    return np.stack([c * v[..., 0] - s * v[..., 1], s * v[..., 0] + c * v[..., 1], v[..., 2]], -1)


def body_positions(geom: Geometry, q):
    """World positions of the link centroids and the load point, shape (..., 5, 3), m."""
    rz, _, _ = body_jacobians(geom, q)
    v = np.stack([rz[..., 0], np.zeros_like(rz[..., 0]), rz[..., 1]], -1)
    return to_world(q, v)


def load_point(geom: Geometry, q):
    """World position of the payload point, shape (..., 3), m."""
    return body_positions(geom, q)[..., LOAD, :]


def load_jacobian(geom: Geometry, q):
    """World-frame linear Jacobian of the payload point Jp, shape (..., 3, 4), m/rad."""
    _, Jv, _ = body_jacobians(geom, q)
    cols = np.swapaxes(Jv[..., LOAD, :, :], -1, -2)  # (..., 4, 3): one vector per column
    return np.swapaxes(to_world(q, cols), -1, -2)


def joint_positions(geom: Geometry, q):
    """World positions of joints 2, 3, 4 and the load point, shape (..., 4, 3), m."""
    q = np.asarray(q)
    L = geom.lengths
    phi = elevations(q)
    seg = np.concatenate([np.zeros(q.shape[:-1] + (1,)), L[1:] * np.cos(phi)], -1)
    segz = np.concatenate([np.zeros(q.shape[:-1] + (1,)), L[1:] * np.sin(phi)], -1)
    seg[..., -1] = geom.load_distance * np.cos(phi[..., -1])
    segz[..., -1] = geom.load_distance * np.sin(phi[..., -1])
    r = L[0] + np.cumsum(seg, -1)
    z = geom.base_height + np.cumsum(segz, -1)
    v = np.stack([r, np.zeros_like(r), z], -1)
    return to_world(q, v)
