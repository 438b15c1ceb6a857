"""Deterministic differentiators for controllers that see only logged samples.

A controller must recompute, from a log, exactly what it commanded (replay to 1e-9 V), so
its velocity and reference derivatives are pure functions of the recorded sequence:

* :func:`reference_derivatives` / :class:`ReferenceDifferentiator`: derivatives of the
  desired angle q_d (noise-free, float64 in the log) from the interpolating polynomial
  through the last few samples (backward differences; exact for polynomials of that degree,
  on any time stamps, so jitter is handled);
* :func:`fading_memory_update` / :class:`FadingMemoryFilter`: the measured angle's velocity
  and acceleration (q_hat, qd_hat, qdd_hat) from the critically damped alpha-beta-gamma
  (fading-memory polynomial) filter, the textbook tracker of a noisy, quantised position
  (Brookner, *Tracking and Kalman Filtering Made Easy*, ch. 1.2: alpha = 1 - th^3,
  beta = 1.5 (1 - th)^2 (1 + th), gamma = 0.5 (1 - th)^3, all three error poles at th).
  It tracks a constant-acceleration motion with zero steady-state error.  filterpy's
  ``filterpy.memory.FadingMemoryFilter`` (order 2) is the same filter for one scalar signal at a
  fixed step; this form is vectorised over the joints and takes each sample's own dt (jittered
  logs), and tests/control/test_filters.py checks it against filterpy's.

Both are plain functions plus a small stateful class that calls them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydrolog.compiled import jit


# ----------------------------------------------------------------- reference derivatives


def _reference_derivatives(times, values, order):
    """:func:`reference_derivatives` on float arrays (compiled as ``reference_derivatives_c``)."""
    k = times.shape[0]
    n = values.shape[1]
    out = np.zeros((order, n))
    if k < 2:
        return out
    # scale time by the newest spacing so the Vandermonde matrix is well conditioned
    h = times[k - 1] - times[k - 2]
    V = np.empty((k, k))  # q(tau) = sum_j c_j tau^j, tau <= 0 with the newest at 0
    for i in range(k):
        tau = (times[i] - times[k - 1]) / h
        V[i, 0] = 1.0
        for j in range(1, k):
            V[i, j] = V[i, j - 1] * tau  # np.vander's running product
    c = np.linalg.solve(V, values)  # (k, n)
    fact = 1.0
    hd = 1.0
    for d in range(1, min(order, k - 1) + 1):
        fact *= d
        hd *= h
        for j in range(n):
            out[d - 1, j] = fact * c[d, j] / hd  # d-th derivative at tau = 0: d! c_d / h^d
    return out


reference_derivatives_c = jit(_reference_derivatives)


def reference_derivatives(times, values, order: int = 3):
    """Derivatives at the newest sample of the polynomial through the given samples.

    Parameters
    ----------
    times : ndarray, shape (k,), s, oldest first, strictly increasing (k >= 1)
    values : ndarray, shape (k, n), rad, the samples of q_d at ``times``
    order : int, how many derivatives to return

    Returns
    -------
    ndarray, shape (order, n): d/dt, d2/dt2, ... of q_d at ``times[-1]`` (rad/s, rad/s^2, ...).
    With k samples the polynomial has degree k - 1; derivatives above it are 0.
    (Compiled by numba when it imports: :mod:`hydrolog.compiled`.)
    """
    return reference_derivatives_c(np.ascontiguousarray(times, float), np.ascontiguousarray(values, float),
                                   int(order))


class ReferenceDifferentiator:
    """Stateful wrapper of :func:`reference_derivatives` over the last ``window`` samples.

    Parameters
    ----------
    n : int, joints; window : int, samples in the fit (polynomial degree window - 1)
    """

    def __init__(self, n: int, window: int = 5):
        self.n = n
        self.window = int(window)
        self.reset()

    def reset(self) -> None:
        self._t = np.empty(self.window)
        self._v = np.empty((self.window, self.n))
        self._m = 0  # samples held, oldest first

    def update(self, t: float, qref) -> np.ndarray:
        """Add a sample; return (qd_d, qdd_d, qddd_d), shape (3, n), rad/s^k."""
        m = self._m
        if m == self.window:  # drop the oldest
            self._t[:-1] = self._t[1:]
            self._v[:-1] = self._v[1:]
            m -= 1
        self._t[m] = float(t)
        self._v[m] = qref
        self._m = m + 1
        return reference_derivatives_c(self._t[:m + 1], self._v[:m + 1], 3)


# ----------------------------------------------------------------- measured-angle tracker


def fading_memory_gains(theta: float) -> tuple[float, float, float]:
    """alpha, beta, gamma of the critically damped g-h-k filter with all poles at ``theta``."""
    th = float(theta)
    return 1.0 - th**3, 1.5 * (1.0 - th) ** 2 * (1.0 + th), 0.5 * (1.0 - th) ** 3


def velocity_response(bandwidth: float, dt: float, omega):
    """|v_hat / qd| of the tracker at steady state for q = sin(omega t) sampled every ``dt``.

    The tracker is linear at a fixed step: s_k = A s_(k-1) + K z_k with A = (I - K c) P (P the
    constant-acceleration prediction of :func:`fading_memory_update`, K = (alpha, beta / dt,
    2 gamma / dt^2), c picks x), so v_hat / z = e_v (zeta I - A)^-1 K zeta at zeta = exp(j omega dt),
    divided by the true velocity's j omega.  About 1 up to the bandwidth (peaking ~1.2 near it),
    falling beyond.

    Parameters
    ----------
    bandwidth : rad/s;  dt : s;  omega : array of rad/s (> 0), any shape

    Returns
    -------
    ndarray, the shape of ``omega``: the gain (1 = the velocity passes unchanged)
    """
    alpha, beta, gamma = fading_memory_gains(np.exp(-bandwidth * dt))
    P = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    K = np.array([alpha, beta / dt, 2.0 * gamma / (dt * dt)])
    A = P - np.outer(K, P[0])
    w = np.asarray(omega, float)
    zeta = np.exp(1j * w * dt)[..., None, None]
    s = np.linalg.solve(zeta * np.eye(3) - A, np.broadcast_to(K[:, None] * zeta, w.shape + (3, 1)))
    return np.abs(s[..., 1, 0] / (1j * w))


def fading_memory_update(state, z, dt: float, gains):
    """One predict-correct step of the alpha-beta-gamma tracker.

    Parameters
    ----------
    state : tuple (x, v, a) of ndarrays, shape (n,): rad, rad/s, rad/s^2
    z : ndarray, shape (n,), rad, the new measurement
    dt : float, s, time since the previous sample
    gains : (alpha, beta, gamma) from :func:`fading_memory_gains`

    Returns
    -------
    (x, v, a): the corrected estimates at the new sample.
    """
    x, v, a = state
    alpha, beta, gamma = gains
    xp = x + v * dt + 0.5 * a * dt * dt
    vp = v + a * dt
    r = z - xp
    return xp + alpha * r, vp + beta * r / dt, a + 2.0 * gamma * r / (dt * dt)


_fading_memory_update = jit(fading_memory_update)


@dataclass
class FadingMemoryFilter:
    """Velocity and acceleration of the measured angles (see :func:`fading_memory_update`).

    bandwidth : rad/s; the poles sit at theta = exp(-bandwidth dt) for the sample time dt.
    The first sample initialises x = z, v = a = 0.  (The step is compiled by numba when it
    imports: :mod:`hydrolog.compiled`.)
    """

    n: int
    bandwidth: float
    dt_nominal: float

    def __post_init__(self):
        self.reset()

    def reset(self) -> None:
        self.state = None
        self._gains = (None, None)

    def gains(self, dt: float):
        if dt != self._gains[0]:  # kept while the step does not change
            self._gains = (dt, fading_memory_gains(np.exp(-self.bandwidth * dt)))
        return self._gains[1]

    def update(self, z, dt: float):
        """Add a measurement ``z`` (rad, shape (n,)) taken ``dt`` s after the previous one."""
        z = np.asarray(z, float)
        if self.state is None:
            self.state = (z.copy(), np.zeros(self.n), np.zeros(self.n))
        else:
            self.state = _fading_memory_update(self.state, z, float(dt), self.gains(dt))
        return self.state
