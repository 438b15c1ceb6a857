"""Recursive least squares with forgetting, covariance bound and projection (eq. 34-36, 38).

Eq. 34 is the continuous law ``Gamma_dot = alpha Gamma - zeta Gamma phi phi^T Gamma`` with the
normalisation ``zeta = (1 + nu phi^T Gamma phi)^-1``, stopped while ``lambda_max(Gamma) > rho_M``.
Its discrete-time counterpart at the sample step h (the textbook exponentially weighted RLS,
Ljung and Soderstrom 1983; Ioannou and Sun 1996, ch. 4.8) is, for the m rows of one sample:

    P-    = P / lambda                                  (forgetting: alpha Gamma)
    S     = I + phi P- phi^T                            (the normalisation zeta, eq. 34)
    K     = P- phi^T S^-1
    theta = theta + K (y - phi theta)                   (eq. 35)
    P     = P- - K phi P-                               (eq. 34: -zeta Gamma phi phi^T Gamma)

with ``lambda = exp(-alpha h)`` (alpha the forgetting rate of eq. 34) and the rows pre-scaled
by the per-joint weights (the ``nu`` of eq. 34).  The covariance bound of eq. 34 is applied in
its diagonal form, per parameter (see :func:`rls_update`): a parameter whose ``P_ii`` exceeds
its bound ``P_bar_ii`` stops forgetting, so P cannot wind up while the data do not excite it.  Eq. 36 projects the update onto the parameter box in the metric of P: a parameter
that leaves [lo, hi] is put back on the face and the others move along P's column, exactly
``(I - P n n^T / n^T P n)`` applied to the step.  Eq. 38's gain reset puts the payload's row
and column of P back to its initial gain.
"""

from __future__ import annotations

import numpy as np

from hydrolog.compiled import jit

#: "no bound" for the compiled step (shape (0,): numba needs one array type)
NO_BOUND = np.zeros(0)


def project_box(theta, P, lo, hi):
    """Eq. 36: put ``theta`` back into [lo, hi] along the P-metric normal of each violated face.

    theta : (n,); P : (n, n); lo, hi : (n,) (use +-inf for a free parameter).  Returns theta.
    """
    if not ((theta > hi).any() or (theta < lo).any()):
        return theta  # inside the box: eq. 36 leaves the update alone
    for _ in range(theta.shape[0]):
        over = theta > hi
        under = theta < lo
        if not (over.any() or under.any()):
            break
        i = int(np.argmax(np.where(over, theta - hi, 0.0) + np.where(under, lo - theta, 0.0)))
        bound = hi[i] if over[i] else lo[i]
        if P[i, i] > 0:
            theta = theta - P[:, i] * ((theta[i] - bound) / P[i, i])  # eq. 36
        theta[i] = bound
    return np.minimum(np.maximum(theta, lo), hi)


def rls_update(theta, P, phi, y, lam, P_bar=None, lo=None, hi=None):
    """One RLS step with forgetting (eq. 34-35), the covariance bound, and projection (eq. 36).

    Time update (forgetting, the ``alpha Gamma`` term of eq. 34), stopped per parameter whose
    variance exceeds its bound (the covariance bound; a parameter that the data do not excite
    stops forgetting without freezing the others: selective forgetting, Parkum et al. 1992):

        P- = D P D,   D = diag(lambda_i^-1/2),  lambda_i = 1 where P_ii > P_bar_i else lambda

    then the measurement update (the ``-zeta Gamma phi phi^T Gamma`` term):

        S = I + phi P- phi^T,  K = P- phi^T S^-1,  theta += K (y - phi theta),  P = P- - K phi P-

    Without a bound this is exactly the textbook exponentially weighted RLS.

    Parameters
    ----------
    theta : ndarray, shape (n,), parameter estimate (SI units of each parameter)
    P : ndarray, shape (n, n), covariance-like gain Gamma of eq. 34
    phi : ndarray, shape (m, n), weighted regressor rows of this sample
    y : ndarray, shape (m,), weighted measured (filtered) torques
    lam : float, forgetting factor in (0, 1]; 1 = no forgetting
    P_bar : ndarray, shape (n,), optional bound on diag(P) (covariance bound of eq. 34)
    lo, hi : ndarray, shape (n,), optional parameter bounds (eq. 36)

    Returns
    -------
    theta : ndarray, shape (n,); P : ndarray, shape (n, n); e : ndarray, shape (m,), the a
    priori residual ``y - phi theta`` (weighted).
    """
    if lam != 1.0:
        if P_bar is None:
            P = P / lam
        else:
            d = np.where(np.diagonal(P) > P_bar, 1.0, lam ** -0.5)  # covariance bound, eq. 34
            P = P * np.outer(d, d)
    PhT = P @ phi.T  # (n, m)
    S = phi @ PhT
    S.flat[:: S.shape[0] + 1] += 1.0
    K = np.linalg.solve(S, PhT.T).T  # (n, m), S symmetric
    e = y - phi @ theta
    theta = theta + K @ e  # eq. 35
    P = P - K @ PhT.T  # eq. 34
    P = 0.5 * (P + P.T)
    if lo is not None:
        theta = project_box(theta, P, lo, hi)
    return theta, P, e


def _project_box_loop(theta, P, lo, hi):
    """Eq. 36 as :func:`project_box`, in place, in loops (the compiled step's form)."""
    n = theta.shape[0]
    inside = True
    for i in range(n):
        if theta[i] > hi[i] or theta[i] < lo[i]:
            inside = False
    if inside:
        return
    for _ in range(n):
        worst, i = -1.0, -1
        for r in range(n):
            v = 0.0
            if theta[r] > hi[r]:
                v = theta[r] - hi[r]
            elif theta[r] < lo[r]:
                v = lo[r] - theta[r]
            if v > 0.0 and (i < 0 or v > worst):
                worst, i = v, r
        if i < 0:
            break
        bound = hi[i] if theta[i] > hi[i] else lo[i]
        if P[i, i] > 0:
            c = (theta[i] - bound) / P[i, i]
            for r in range(n):
                theta[r] = theta[r] - P[r, i] * c  # eq. 36
        theta[i] = bound
    for r in range(n):
        theta[r] = min(max(theta[r], lo[r]), hi[r])


_project_box_c = jit(_project_box_loop)


def _rls_step(theta, P, phi, y, lam, P_bar, lo, hi):
    """:func:`rls_update` in place on ``theta`` (n,) and ``P`` (n, n), compiled by
    :func:`hydrolog.compiled.jit` (plain Python without numba): the same forgetting, bound
    and projection, the measurement update row by row (equal to the block form to rounding).

    ``P_bar``, ``lo``, ``hi`` of shape (0,) mean "none".  Returns the a priori residual (m,).
    """
    n = theta.shape[0]
    if lam != 1.0:
        if P_bar.shape[0] == 0:
            for i in range(n):
                for j in range(n):
                    P[i, j] = P[i, j] / lam
        else:
            d = np.empty(n)
            for i in range(n):
                d[i] = 1.0 if P[i, i] > P_bar[i] else lam ** -0.5  # covariance bound, eq. 34
            for i in range(n):
                for j in range(n):
                    P[i, j] = P[i, j] * (d[i] * d[j])
    m = phi.shape[0]
    e = np.empty(m)
    for r in range(m):  # the a priori residual, against the estimate before the update
        acc = 0.0
        for c in range(n):
            acc += phi[r, c] * theta[c]
        e[r] = y[r] - acc
    # the m rows one at a time: with unit noise per row, m scalar updates without forgetting
    # between them are exactly the block update of rls_update (S = I + phi P phi^T), at
    # O(m n^2) instead of an m x m solve
    Pp = np.empty(n)
    for r in range(m):
        s = 1.0
        er = y[r]
        for i in range(n):
            acc = 0.0
            for c in range(n):
                acc += P[i, c] * phi[r, c]
            Pp[i] = acc  # P phi_r^T
            s += phi[r, i] * acc  # 1 + phi_r P phi_r^T (eq. 34's normalisation)
            er -= phi[r, i] * theta[i]
        g = er / s
        for i in range(n):
            theta[i] += Pp[i] * g  # eq. 35
            for c in range(n):
                P[i, c] -= Pp[i] * Pp[c] / s  # eq. 34
    for i in range(n):
        for j in range(i + 1, n):
            v = 0.5 * (P[i, j] + P[j, i])
            P[i, j] = v
            P[j, i] = v
    if lo.shape[0] != 0:
        _project_box_c(theta, P, lo, hi)
    return e


rls_step = jit(_rls_step)


class RLS:
    """Stateful RLS: holds theta and P, applies :func:`rls_update`, resets gains (eq. 38).

    Parameters
    ----------
    theta0 : (n,); P0 : (n,) initial diagonal of P (the Gamma_bar of eq. 38)
    lam : forgetting factor per step; bound : (n,) or None, covariance bound on diag(P)
    lo, hi : (n,) or None, parameter bounds
    """

    def __init__(self, theta0, P0, lam=1.0, bound=None, lo=None, hi=None):
        self.theta0 = np.array(theta0, float)
        self.P0 = np.array(P0, float)
        self.lam = float(lam)
        self.bound = None if bound is None else np.array(bound, float)
        self.lo = None if lo is None else np.array(lo, float)
        self.hi = None if hi is None else np.array(hi, float)
        self.reset()

    def reset(self):
        self.theta = self.theta0.copy()
        self.P = np.diag(self.P0)
        self.n_updates = 0

    def update(self, phi, y, lam=None):
        """One step; returns the a priori residual, shape (m,)."""
        e = rls_step(self.theta, self.P, np.ascontiguousarray(phi, float), np.ascontiguousarray(y, float),
                     float(self.lam if lam is None else lam), NO_BOUND if self.bound is None else self.bound,
                     NO_BOUND if self.lo is None else self.lo, NO_BOUND if self.hi is None else self.hi)
        self.n_updates += 1
        return e

    def reset_gain(self, i: int = 0, value: float | None = None):
        """Eq. 38: Gamma_i <- Gamma_bar_i (row and column i of P back to the initial gain)."""
        self.P[i, :] = 0.0
        self.P[:, i] = 0.0
        self.P[i, i] = self.P0[i] if value is None else value
