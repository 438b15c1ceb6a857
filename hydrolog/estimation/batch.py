"""Offline batch least squares on the same filtered regressors as RLS (the reference) and the
excitation figure; the identification behind ``hydrolog calibrate`` that rides on them is
:mod:`hydrolog.estimation.calibrate`.
"""

from __future__ import annotations

import numpy as np

from hydrolog.compiled import HAVE_NUMBA, jit
from hydrolog.errors import EstimationError
from hydrolog.model.kernel import THETA


def batch_ls(Phi, y, theta0=None, P0=None):
    """Least squares ``min |y - Phi theta|^2 (+ (theta - theta0)^T P0^-1 (theta - theta0))``.

    Parameters
    ----------
    Phi : ndarray, shape (K, m, n) or (M, n), weighted regressor rows
    y : ndarray, shape (K, m) or (M,), weighted torques
    theta0 : (n,), P0 : (n,) optional prior (the initial state of RLS: with it the batch
        solution equals RLS without forgetting exactly)

    Returns
    -------
    theta : (n,); cov : (n, n) = s^2 (A^T A)^-1 (naive, white residuals); s2 : residual variance
    """
    A = np.asarray(Phi, float).reshape(-1, np.shape(Phi)[-1])
    b = np.asarray(y, float).reshape(-1)
    ok = np.all(np.isfinite(A), 1) & np.isfinite(b)
    A, b = A[ok], b[ok]
    n = A.shape[1]
    if A.shape[0] < n:
        raise EstimationError(f"batch least squares needs at least {n} rows, got {A.shape[0]}")
    H = A.T @ A
    g = A.T @ b
    if theta0 is not None:
        Pinv = 1.0 / np.asarray(P0, float)
        H = H + np.diag(Pinv)
        g = g + Pinv * np.asarray(theta0, float)
    theta = np.linalg.solve(H, g)
    r = b - A @ theta
    dof = max(A.shape[0] - n, 1)
    s2 = float(r @ r) / dof
    return theta, s2 * np.linalg.inv(H), s2


def vif(A, j: int = 0) -> float:
    """Variance inflation of column ``j`` of ``A`` (M, n) against the others (uncentred):
    ``(A^T A)_jj [(A^T A)^-1]_jj``.  1 = orthogonal; large = collinear."""
    H = A.T @ A
    try:
        Hi = np.linalg.inv(H)
    except np.linalg.LinAlgError:
        return float("inf")
    return float(H[j, j] * Hi[j, j])


def _vif_sub(H, cols) -> float:
    """VIF of the first of ``cols`` from the normal matrix H (17, 17) restricted to cols."""
    Hs = H[np.ix_(cols, cols)]
    try:
        Hi = np.linalg.inv(Hs)
    except np.linalg.LinAlgError:
        return float("inf")
    return float(Hs[0, 0] * Hi[0, 0])


def _normal_matrix(Phi, use, w, H):
    """H += sum over the samples k with use[k] of A_k^T A_k, A_k = diag(w) Phi_k (plain loops,
    compiled as :data:`normal_matrix`).

    Phi : (K, m, n); use : (K,) bool; w : (m,) row weights; H : (n, n), updated in place.
    Sample by sample, joint by joint, in order, so that a log fed piece by piece sums exactly
    as it would at once; the regressor's zeros (friction and offsets are diagonal) are skipped,
    which changes no sum.
    """
    K, m, n = Phi.shape
    nz = np.empty(n, np.int64)
    val = np.empty(n)
    for k in range(K):
        if not use[k]:
            continue
        for i in range(m):
            cnt = 0
            for c in range(n):
                v = Phi[k, i, c] * w[i]
                if v != 0.0:
                    nz[cnt] = c
                    val[cnt] = v
                    cnt += 1
            for a in range(cnt):
                va = val[a]
                ra = nz[a]
                for b in range(a, cnt):
                    H[ra, nz[b]] += va * val[b]
    for r in range(n):  # the lower triangle from the upper
        for c in range(r):
            H[r, c] = H[c, r]


_normal_matrix_c = jit(_normal_matrix)


def normal_matrix(Phi, use, w, H) -> None:
    """:func:`_normal_matrix` compiled; without numba numpy's einsum on the used rows (the
    plain loops would take seconds an hour of log; the sum then differs in order only)."""
    if HAVE_NUMBA:
        _normal_matrix_c(Phi, use, w, H)
    else:
        A = Phi[use] * w[None, :, None]
        H += np.einsum("kin,kim->nm", A, A)


def excitation_report(H, count: int, est) -> dict:
    """How well the log excites the payload against what is estimated, over the learnt samples.

    ``payload_excitation`` = 1 / VIF of the payload column against the other estimated columns
    (weighted rows, whole log).  Also the VIF if constant offsets were estimated too and if
    everything of eq. 6 were, and a sentence for the user.  H : (17, 17) the weighted normal
    matrix of the learnt samples (:func:`normal_matrix`); count : how many they are.
    """
    if count < 20:
        return {"payload_excitation": 0.0, "vif": None, "vif_with_offsets": None, "vif_all": None,
                "message": "too few usable samples to judge the excitation"}
    E = [int(i) for i in est.E]
    v = _vif_sub(H, E)
    v2 = _vif_sub(H, sorted(set(E) | set(THETA.indices("off"))))
    v3 = _vif_sub(H, list(range(THETA.size)))
    exc = 1.0 / v if np.isfinite(v) and v > 0 else 0.0
    if exc < 0.1:
        msg = (f"poor: the payload is nearly collinear with the other estimated parameters "
               f"(variance inflation {v:.0f}); the estimate may wander; add motion through "
               f"different poses and speeds")
    elif v2 > 10 * max(v, 1.0):
        msg = (f"good for the chosen parameters (VIF {v:.1f}); estimating constant torque offsets "
               f"too would inflate the payload's variance {v2:.0f}-fold (offset vs payload gravity "
               f"collinearity over this motion), so take offsets from a calibrated rig file")
    else:
        msg = f"good (variance inflation {v:.1f})"
    return {"payload_excitation": exc, "vif": v, "vif_with_offsets": v2, "vif_all": v3,
            "message": msg}


def hac_payload_variance(A, r, Hinv, lags: int) -> float:
    """Newey-West (Bartlett) variance of the payload's LS estimate for autocorrelated residuals.

    A : (K, m, n) weighted rows per sample; r : (K, m) residuals; Hinv : (n, n) = (A^T A)^-1.
    """
    s = np.einsum("kin,ki->kn", A, r) @ Hinv[:, 0]  # per-sample influence on theta_0
    s = s - s.mean()
    K = len(s)
    v = float(s @ s)
    for L in range(1, min(lags, K - 1) + 1):
        v += 2.0 * (1.0 - L / (lags + 1)) * float(s[L:] @ s[:-L])
    return v


def residual_scale(r, block: int) -> float:
    """The variance of one row of weighted residuals ``r`` (n, m) as a least-squares fit should
    count it: the per-joint variance times the integrated autocorrelation time by batch means
    (blocks of ``block`` samples: the block means' variance times ``block`` over the variance,
    at least 1), averaged over the m columns (joints, chambers).  Filtered regressors and a
    seal's slow friction make neighbouring rows far from independent."""
    r = np.asarray(r, float)
    n = r.shape[0] // block
    if n < 4:
        return float(np.mean(r**2))
    v = r.var(0)
    means = r[: n * block].reshape(n, block, -1).mean(1)
    tau = np.where(v > 0, block * means.var(0) / np.where(v > 0, v, 1.0), 1.0)
    return float(np.mean(np.mean(r**2, 0) * np.maximum(tau, 1.0)))
