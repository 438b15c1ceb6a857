"""The dynamics kernel's body columns for one state, on floats: what DIARC's compiled step
evaluates three times a sample (docs/kernel.md).  (The momenta of eq. 32 have their compiled
loop in the kernel itself, :data:`hydrolog.model.kernel.momentum_force_rows`.)

The same closed form as :class:`hydrolog.model.kernel.Kernel` (its module docstring has the
equations), written as scalar loops over the 5 bodies and 3 pitch elevations so that numba
compiles it (:func:`hydrolog.compiled.jit`; plain Python otherwise).  The sums run in the
kernel's order (j = 0, 1, 2), so the two agree to rounding; tests/model/test_onestate.py checks
them on random states and inertias to 1e-12.

``kc`` is the kernel's constants as one flat array (:func:`pack`): per body b, the row
``kc[b] = (r0, c_0, c_1, c_2, rod_0, rod_1, rod_2, ka, kp, dk_0, dk_1, dk_2, kpr_0, kpr_1, kpr_2, g)``
(m, m, one-hot, m^2, m^2, m^2, m^2, m/s^2; shape (5, 16)).
"""

from __future__ import annotations

import numpy as np

from hydrolog.compiled import jit

N_BODIES = 5
KC_WIDTH = 16
_R0, _C, _ROD, _KA, _KP, _DK, _KPR, _G = 0, 1, 4, 7, 8, 9, 12, 15


def pack(kernel) -> np.ndarray:
    """The constants of a :class:`hydrolog.model.kernel.Kernel` as the (5, 16) array ``kc``."""
    kc = np.empty((N_BODIES, KC_WIDTH))
    kc[:, _R0] = kernel.r0
    kc[:, _C:_C + 3] = kernel.c
    kc[:, _ROD:_ROD + 3] = kernel.rod
    kc[:, _KA] = kernel.ka
    kc[:, _KP] = kernel.kp
    kc[:, _DK:_DK + 3] = kernel.dk
    kc[:, _KPR:_KPR + 3] = kernel.kpr
    kc[:, _G] = kernel.g
    return np.ascontiguousarray(kc)


@jit
def _pieces(kc, q):
    """Kernel._pieces for one state: cos/sin of the elevations (3,), J1 (5,), dJ1 (5, 3),
    cos(phi_i - phi_j) and sin(phi_i - phi_j) (3, 3)."""
    cp = np.empty(3)
    sp = np.empty(3)
    J1 = np.empty(N_BODIES)
    dJ1 = np.empty((N_BODIES, 3))
    cos_ij = np.empty((3, 3))
    sin_ij = np.empty((3, 3))
    phi = 0.0
    for i in range(3):
        phi += q[i + 1]  # phi = cumsum(q[1:])
        cp[i] = np.cos(phi)
        sp[i] = np.sin(phi)
    for b in range(N_BODIES):
        r = kc[b, _R0]
        sa = 0.0
        for i in range(3):
            r += cp[i] * kc[b, _C + i]
            sa += sp[i] * kc[b, _ROD + i]
        J1[b] = r * r + kc[b, _KP] + (kc[b, _KA] - kc[b, _KP]) * sa * sa
        for i in range(3):
            dJ1[b, i] = -2.0 * r * kc[b, _C + i] * sp[i] + 2.0 * kc[b, _DK + i] * (sp[i] * cp[i])
    for i in range(3):
        for j in range(3):
            cos_ij[i, j] = cp[i] * cp[j] + sp[i] * sp[j]
            sin_ij[i, j] = sp[i] * cp[j] - cp[i] * sp[j]
    return cp, sp, J1, dJ1, cos_ij, sin_ij


@jit
def _to_q(v0, vp, out, b):
    """Joint-space Tf^T v of one body's x-space parts (v0, vp[0:3]) into out[b] (4,)."""
    out[b, 0] = v0
    out[b, 3] = vp[2]
    out[b, 2] = vp[1] + vp[2]
    out[b, 1] = vp[0] + out[b, 2]


@jit
def columns_one(kc, q, qd, qdd, qd_c, out):
    """M_b qdd + C_b(q, qd) qd_c + G_b of every body for one state (Kernel.columns), N m/kg.

    q, qd, qdd, qd_c : (4,) rad, rad/s, rad/s^2, rad/s;  out : (5, 4), written.
    """
    cp, sp, J1, dJ1, cos_ij, sin_ij = _pieces(kc, q)
    phid = np.empty(3)
    phidd = np.empty(3)
    phidc = np.empty(3)
    a = b_ = c_ = 0.0
    for i in range(3):
        a += qd[i + 1]
        b_ += qdd[i + 1]
        c_ += qd_c[i + 1]
        phid[i], phidd[i], phidc[i] = a, b_, c_
    w1, a1, v1 = qd[0], qdd[0], qd_c[0]
    inner = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            inner[i, j] = cos_ij[i, j] * phidd[j] + sin_ij[i, j] * (phid[j] * phidc[j])
    colp = np.empty(3)
    for b in range(N_BODIES):
        e1 = 0.0
        e2 = 0.0
        for i in range(3):
            e1 += dJ1[b, i] * phid[i]
            e2 += dJ1[b, i] * phidc[i]
        col0 = J1[b] * a1 + 0.5 * e1 * v1 + 0.5 * e2 * w1
        for i in range(3):
            s = 0.0
            for j in range(3):
                s += kc[b, _C + j] * inner[i, j]
            ci = kc[b, _C + i]
            colp[i] = (ci * s + kc[b, _KPR + i] * phidd[i] - 0.5 * dJ1[b, i] * (w1 * v1)
                       + kc[b, _G] * ci * cp[i])
        _to_q(col0, colp, out, b)
