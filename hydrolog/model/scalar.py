"""The dynamics kernel's one scalar form: M, C, G of weighted sums of the bodies at one state
on floats, for the compiled closed loop (docs/kernel.md).

:class:`hydrolog.model.kernel.Kernel` is the batched numpy form (its module docstring has the
equations).  The compiled closed loop evaluates the same closed form one state at a time, where
numpy's per-call overhead would dominate; this module is the only place that does so.  Its one
function, :func:`terms`, is what all three run:

- the plant's substep (:mod:`hydrolog.sim.fast`): M(q) and C(q, qd) qd + G(q) of eq. 1 for the
  bodies with their masses (one weight set: eq. 3's sum with the masses m_b);
- DIARC's phi_1m (eq. 13, :mod:`hydrolog.control.law`): the body columns M_b qdd + C_b qd_c + G_b
  of eq. 7 (five weight sets, one per unit-mass body);
- the estimator's per-sample rows (:mod:`hydrolog.estimation.online`, and
  ``Kernel.momentum_and_force`` over a log): p_b = M_b qd and G_b - k_b with k_b = C_b^T qd, the
  two parts of eq. 32's body column (the same five sets).

Everything the closed form needs is linear in the bodies' masses, so a weight set w_b folds into
a few constants once (:func:`fold`, numpy): with ``r_b = r0_b + sum_i c_bi cos phi_i``,

    A_ij = sum_b w_b c_bi c_bj,  R_i = sum_b w_b r0_b c_bi,  R0 = sum_b w_b r0_b^2,  a_i = sum_b w_b c_bi,
    P_i = sum_b w_b kp_b [rod_b = i],  E_i = sum_b w_b (ka_b - kp_b) [rod_b = i],  J0 = sum_b w_b kp_b

and at a state (x = (q1, phi), phi = T q[1:], cp_i, sp_i = cos, sin phi_i):

    J1     = R0 + 2 sum_i R_i cp_i + sum_ij A_ij cp_i cp_j + J0 + sum_i E_i sp_i^2      (slew inertia)
    dJ1_i  = -2 sp_i (R_i + sum_j A_ij cp_j) + 2 E_i sp_i cp_i
    Mphi_ij = A_ij cos(phi_i - phi_j) + delta_ij P_i,   G_i = g a_i cp_i

with the Christoffel symbols of ``Kernel``'s docstring: ``col_0 = J1 a1 + 1/2 (dJ1 . phid) v1 +
1/2 (dJ1 . phidc) w1``, ``col_i = sum_j A_ij (cos_ij phidd_j + sin_ij phid_j phidc_j) + P_i phidd_i
- 1/2 dJ1_i w1 v1 + G_i``, ``p = Mx xd`` and ``k_i = 1/2 dJ1_i w1^2 - phid_i sum_j A_ij sin_ij phid_j``;
joint space follows by T^T (suffix sums over the elevations; M_q = Tf^T M_x Tf).

Compiled by numba when it imports, plain Python otherwise (:func:`hydrolog.compiled.jit`).
tests/model/test_scalar.py checks every output against ``Kernel`` and the complex-step oracle on
random states, inertias, payload radii and masses, to 1e-12.
"""

from __future__ import annotations

import numpy as np

from hydrolog.compiled import jit

N_BODIES = 5
#: the folded constants of one weight set (a row of ``kw``), and the last entry g (m/s^2)
KW = ("A00", "A01", "A02", "A11", "A12", "A22", "R1", "R2", "R3", "R0", "a1", "a2", "a3",
      "P1", "P2", "P3", "E1", "E2", "E3", "J0", "g")
#: one output row of :func:`terms`: J1, the pitch block T^T Mphi T (x00, x01, x02, x11, x12, x22),
#: the column M qdd + C(q, qd) qd_c + G (4), the momentum p = M qd (4), f = G - C^T qd (4)
OUT = 19
O_J1, O_X, O_COL, O_P, O_F = 0, 1, 7, 11, 15
#: what :func:`terms` computes (``what``, added): the mass matrix and the column; the momenta
WANT_COLUMNS, WANT_MOMENTA = 1, 2
(_A00, _A01, _A02, _A11, _A12, _A22, _R1, _R2, _R3, _R0, _a1, _a2, _a3, _P1, _P2, _P3, _E1, _E2, _E3,
 _J0, _G) = range(len(KW))


def fold(kernel, weights) -> np.ndarray:
    """The constants :func:`terms` takes for weight sets ``weights`` (K, 5) of the bodies of a
    :class:`hydrolog.model.kernel.Kernel` (its unit-mass geometry and inertias): shape (K, len(KW)).

    Weights m (5,) give the arm with those masses (eq. 3); the identity gives the unit-mass
    bodies one by one (each sum has one non-zero term, so the constants are the body's own)."""
    W = np.atleast_2d(np.asarray(weights, float))
    c, r0, rod = kernel.c, kernel.r0, kernel.rod
    kw = np.empty((W.shape[0], len(KW)))
    for k, w in enumerate(W):
        A = np.einsum("b,bi,bj->ij", w, c, c)
        kw[k, _A00:_A22 + 1] = A[0, 0], A[0, 1], A[0, 2], A[1, 1], A[1, 2], A[2, 2]
        kw[k, _R1:_R3 + 1] = (w * r0) @ c
        kw[k, _R0] = w @ (r0 * r0)
        kw[k, _a1:_a3 + 1] = w @ c
        kw[k, _P1:_P3 + 1] = (w * kernel.kp) @ rod
        kw[k, _E1:_E3 + 1] = (w * (kernel.ka - kernel.kp)) @ rod
        kw[k, _J0] = w @ kernel.kp
        kw[k, _G] = kernel.g
    return np.ascontiguousarray(kw)


def output() -> np.ndarray:
    """An output array for :func:`terms` with one weight set."""
    return np.zeros((1, OUT))


@jit
def terms(kw, q, qd, qdd, qd_c, what, out):
    """M, the column M qdd + C(q, qd) qd_c + G and the momenta of each weight set at one state.

    Parameters
    ----------
    kw : ndarray, shape (K, len(KW)): the folded constants (:func:`fold`)
    q, qd, qdd, qd_c : ndarray, shape (4,): rad, rad/s, rad/s^2, rad/s (C is C(q, qd); the
        momenta use qd)
    what : int, WANT_COLUMNS and/or WANT_MOMENTA (added)
    out : ndarray, shape (K, OUT), written (rows :data:`OUT`'s layout; SI per unit of weight:
        kg m^2, N m, kg m^2/s, N m); entries not asked for are left as they were
    """
    f2 = q[1] + q[2]  # phi = cumsum(q[1:])
    f3 = f2 + q[3]
    c1, s1 = np.cos(q[1]), np.sin(q[1])
    c2, s2 = np.cos(f2), np.sin(f2)
    c3, s3 = np.cos(f3), np.sin(f3)
    C12 = c1 * c2 + s1 * s2  # cos(phi_i - phi_j)
    C13 = c1 * c3 + s1 * s3
    C23 = c2 * c3 + s2 * s3
    C11 = c1 * c1 + s1 * s1
    C22 = c2 * c2 + s2 * s2
    C33 = c3 * c3 + s3 * s3
    S12 = s1 * c2 - c1 * s2  # sin(phi_i - phi_j); S_ji = -S_ij, S_ii = 0
    S13 = s1 * c3 - c1 * s3
    S23 = s2 * c3 - c2 * s3
    w1 = qd[0]
    v1d = qd[1]  # phid = T qd[1:]
    v2d = v1d + qd[2]
    v3d = v2d + qd[3]
    cols = (what & WANT_COLUMNS) != 0
    moms = (what & WANT_MOMENTA) != 0
    for k in range(kw.shape[0]):
        A00, A01, A02 = kw[k, _A00], kw[k, _A01], kw[k, _A02]
        A11, A12, A22 = kw[k, _A11], kw[k, _A12], kw[k, _A22]
        P1, P2, P3 = kw[k, _P1], kw[k, _P2], kw[k, _P3]
        E1, E2, E3 = kw[k, _E1], kw[k, _E2], kw[k, _E3]
        g = kw[k, _G]
        # r-weighted sums: sum_b w_b r_b c_bi = R_i + sum_j A_ij cp_j
        t1 = kw[k, _R1] + A00 * c1 + A01 * c2 + A02 * c3
        t2 = kw[k, _R2] + A01 * c1 + A11 * c2 + A12 * c3
        t3 = kw[k, _R3] + A02 * c1 + A12 * c2 + A22 * c3
        rr = kw[k, _R0] + kw[k, _R1] * c1 + kw[k, _R2] * c2 + kw[k, _R3] * c3 + (t1 * c1 + t2 * c2 + t3 * c3)
        J1 = rr + kw[k, _J0] + E1 * s1 * s1 + E2 * s2 * s2 + E3 * s3 * s3
        d1 = -2.0 * s1 * t1 + 2.0 * E1 * (s1 * c1)  # dJ1/dphi_i
        d2 = -2.0 * s2 * t2 + 2.0 * E2 * (s2 * c2)
        d3 = -2.0 * s3 * t3 + 2.0 * E3 * (s3 * c3)
        # the pitch block Mphi and gravity, x-space
        m11 = A00 * C11 + P1
        m22 = A11 * C22 + P2
        m33 = A22 * C33 + P3
        m12 = A01 * C12
        m13 = A02 * C13
        m23 = A12 * C23
        G1, G2, G3 = g * kw[k, _a1] * c1, g * kw[k, _a2] * c2, g * kw[k, _a3] * c3
        if cols:
            out[k, O_J1] = J1
            # T^T Mphi T: (k, l) entry = sum over i >= k, j >= l
            out[k, O_X + 5] = m33
            out[k, O_X + 4] = m23 + m33
            out[k, O_X + 3] = m22 + 2.0 * m23 + m33
            out[k, O_X + 2] = m13 + m23 + m33
            out[k, O_X + 1] = (m12 + m13) + (m22 + m23) + (m23 + m33)
            out[k, O_X] = m11 + m22 + m33 + 2.0 * (m12 + m13 + m23)
            a1 = qdd[0]
            p1dd = qdd[1]
            p2dd = p1dd + qdd[2]
            p3dd = p2dd + qdd[3]
            v1 = qd_c[0]
            p1c = qd_c[1]
            p2c = p1c + qd_c[2]
            p3c = p2c + qd_c[3]
            col0 = (J1 * a1 + 0.5 * (d1 * v1d + d2 * v2d + d3 * v3d) * v1
                    + 0.5 * (d1 * p1c + d2 * p2c + d3 * p3c) * w1)
            e1, e2, e3 = v1d * p1c, v2d * p2c, v3d * p3c  # phid_j phidc_j
            half = 0.5 * w1 * v1
            col1 = (m11 * p1dd + m12 * p2dd + m13 * p3dd + A01 * S12 * e2 + A02 * S13 * e3
                    - half * d1 + G1)
            col2 = (m12 * p1dd + m22 * p2dd + m23 * p3dd - A01 * S12 * e1 + A12 * S23 * e3
                    - half * d2 + G2)
            col3 = (m13 * p1dd + m23 * p2dd + m33 * p3dd - A02 * S13 * e1 - A12 * S23 * e2
                    - half * d3 + G3)
            out[k, O_COL] = col0
            out[k, O_COL + 3] = col3
            out[k, O_COL + 2] = col2 + col3
            out[k, O_COL + 1] = col1 + (col2 + col3)
        if moms:
            p1 = m11 * v1d + m12 * v2d + m13 * v3d
            p2 = m12 * v1d + m22 * v2d + m23 * v3d
            p3 = m13 * v1d + m23 * v2d + m33 * v3d
            # dT/dphi_i = 1/2 dJ1_i w1^2 - phid_i sum_j A_ij sin_ij phid_j; dT/dq1 = 0 (cyclic)
            ww = 0.5 * (w1 * w1)
            k1 = ww * d1 - v1d * (A01 * S12 * v2d + A02 * S13 * v3d)
            k2 = ww * d2 - v2d * (-A01 * S12 * v1d + A12 * S23 * v3d)
            k3 = ww * d3 - v3d * (-A02 * S13 * v1d - A12 * S23 * v2d)
            out[k, O_P] = J1 * w1
            out[k, O_P + 3] = p3
            out[k, O_P + 2] = p2 + p3
            out[k, O_P + 1] = p1 + (p2 + p3)
            out[k, O_F] = 0.0
            out[k, O_F + 3] = G3 - k3
            out[k, O_F + 2] = (G2 + G3) - (k2 + k3)
            out[k, O_F + 1] = (G1 + G2 + G3) - (k1 + k2 + k3)


@jit
def momentum_force_rows(kw, q, qd, p, f):
    """p_b = M_b qd and f_b = G_b - k_b of every body (``kw`` the unit-mass bodies, K = 5),
    sample by sample: q, qd (N, 4) rad, rad/s; p, f (N, 20), written, entry 4 b + i."""
    K = kw.shape[0]
    out = np.zeros((K, OUT))
    for n in range(q.shape[0]):
        terms(kw, q[n], qd[n], qd[n], qd[n], WANT_MOMENTA, out)
        for b in range(K):
            for i in range(4):
                p[n, 4 * b + i] = out[b, O_P + i]
                f[n, 4 * b + i] = out[b, O_F + i]
