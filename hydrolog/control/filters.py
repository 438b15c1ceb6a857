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


# ----------------------------------------------------------------- reference derivatives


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
    """
    times = np.asarray(times, float)
    values = np.asarray(values, float)
    k = len(times)
    out = np.zeros((order, values.shape[1]))
    if k < 2:
        return out
    # scale time by the newest spacing so the Vandermonde matrix is well conditioned
    h = times[-1] - times[-2]
    tau = (times - times[-1]) / h  # <= 0, newest at 0
    V = np.vander(tau, k, increasing=True)  # q(tau) = sum_j c_j tau^j
    c = np.linalg.solve(V, values)  # (k, n)
    fact = 1.0
    for d in range(1, min(order, k - 1) + 1):
        fact *= d
        out[d - 1] = fact * c[d] / h**d  # d-th derivative at tau = 0: d! c_d / h^d
    return out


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
        self._t: list[float] = []
        self._v: list[np.ndarray] = []

    def update(self, t: float, qref) -> np.ndarray:
        """Add a sample; return (qd_d, qdd_d, qddd_d), shape (3, n), rad/s^k."""
        self._t.append(float(t))
        self._v.append(np.array(qref, float))
        if len(self._t) > self.window:
            del self._t[0], self._v[0]
        return reference_derivatives(np.array(self._t), np.array(self._v), order=3)


# ----------------------------------------------------------------- measured-angle tracker


def fading_memory_gains(theta: float) -> tuple[float, float, float]:
    """alpha, beta, gamma of the critically damped g-h-k filter with all poles at ``theta``."""
    th = float(theta)
    return 1.0 - th**3, 1.5 * (1.0 - th) ** 2 * (1.0 + th), 0.5 * (1.0 - th) ** 3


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
    r = np.asarray(z, float) - xp
    return xp + alpha * r, vp + beta * r / dt, a + 2.0 * gamma * r / (dt * dt)


@dataclass
class FadingMemoryFilter:
    """Velocity and acceleration of the measured angles (see :func:`fading_memory_update`).

    bandwidth : rad/s; the poles sit at theta = exp(-bandwidth dt) for the sample time dt.
    The first sample initialises x = z, v = a = 0.
    """

    n: int
    bandwidth: float
    dt_nominal: float

    def __post_init__(self):
        self.reset()

    def reset(self) -> None:
        self.state = None

    def gains(self, dt: float):
        return fading_memory_gains(np.exp(-self.bandwidth * dt))

    def update(self, z, dt: float):
        """Add a measurement ``z`` (rad, shape (n,)) taken ``dt`` s after the previous one."""
        z = np.asarray(z, float)
        if self.state is None:
            self.state = (z.copy(), np.zeros(self.n), np.zeros(self.n))
        else:
            self.state = fading_memory_update(self.state, z, dt, self.gains(dt))
        return self.state
