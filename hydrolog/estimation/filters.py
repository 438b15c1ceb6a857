"""The first-order filter of eq. 31 and its derivative form, discretised exactly.

Eq. 31 is ``sigma xf_dot + xf = x``, i.e. ``xf = 1/(sigma s + 1) [x]``.  The paper steps it
with forward Euler (``xf_next = xf_dot ts + xf``); here it is discretised *exactly* under a
first-order hold (the input taken piecewise linear between samples, as the field does for
sampled-data filters), which is exact for ramps and needs no ``ts << sigma``:

    a  = exp(-h / sigma)
    xf[k+1] = a xf[k] + b0 x[k] + b1 x[k+1],   b1 = 1 - sigma (1 - a) / h,  b0 = (1 - a) - b1

The derivative filter of the same family is ``s/(sigma s + 1) = (1 - 1/(sigma s + 1)) / sigma``:
``xd = (x - xf) / sigma``; it gives velocities from angles and the ``d/dt`` part of the
filtered regressor (eq. 32).  Filters start at rest on their first input (``xf = x``), which
removes the ``e^(-t/sigma) x(0)`` transient that the paper discusses after eq. 31.
"""

from __future__ import annotations

import numpy as np

from hydrolog.compiled import HAVE_NUMBA, jit


def foh_coeffs(sigma: float, h: float) -> tuple[float, float, float]:
    """(a, b0, b1) of the exact first-order-hold discretisation of 1/(sigma s + 1).

    sigma : s, time constant (> 0); h : s, step (> 0)
    """
    a = float(np.exp(-h / sigma))
    b1 = 1.0 - sigma * (1.0 - a) / h
    b0 = (1.0 - a) - b1
    return a, b0, b1


def lowpass_step(xf, x_prev, x, a, b0, b1):
    """One step of eq. 31 (textbook form): the new filtered value, same shape as ``x``."""
    return a * xf + b0 * x_prev + b1 * x  # eq. 31, exact FOH step


def lowpass_array(x, sigma: float, h: float, x0=None):
    """Filter ``x`` (shape (N, ...)) along axis 0 with 1/(sigma s+1) at a uniform step ``h``.

    Starts at rest on ``x0`` (default ``x[0]``): the same numbers as repeated
    :func:`lowpass_step` from ``xf = x[0]``.
    """
    x = np.asarray(x, float)
    x0 = x[0] if x0 is None else np.asarray(x0, float)
    return lowpass_piece(x, foh_coeffs(sigma, h), rest_state(foh_coeffs(sigma, h), x0))[0]


def rest_state(coeffs, x0):
    """The state of :func:`lowpass_piece` at rest on ``x0`` (shape (...)): y[-1] = x[-1] = x0."""
    a, b0, _ = coeffs
    x0 = np.asarray(x0, float)
    return (a * x0 + b0 * x0)[None]  # direct form II transposed, as scipy.signal.lfiltic gives


def _lowpass_loop(x, a, b0, b1, z, y):
    """scipy.signal.lfilter([b1, b0], [1, -a]) along axis 0 of x (n, m), state z (m,) updated
    in place, output into y (n, m): its direct form II transposed with its order of operations,
    so the numbers are lfilter's (plain loops, compiled as :data:`lowpass_loop`)."""
    n, m = x.shape
    na = -a
    for k in range(n):
        for c in range(m):
            xk = x[k, c]
            yk = z[c] + b1 * xk
            z[c] = xk * b0 - yk * na
            y[k, c] = yk


lowpass_loop = jit(_lowpass_loop)


def lowpass_piece(x, coeffs, zi):
    """One piece of a signal through 1/(sigma s+1) at a uniform step: (y, zf).

    x : (n, ...) along axis 0; coeffs : (a, b0, b1) of :func:`foh_coeffs`; zi : (1, ...) the
    state after the previous piece (:func:`rest_state` to start).  Feeding a signal piece by
    piece, each with the last piece's ``zf``, gives the numbers of the whole signal at once.
    Compiled (:data:`lowpass_loop`) when numba imports, else scipy.signal.lfilter (the same
    arithmetic; scipy.signal costs about 1 s and 55 MB to import).
    """
    a, b0, b1 = coeffs
    x = np.asarray(x, float)
    if not HAVE_NUMBA:
        from scipy.signal import lfilter

        # y[k] - a y[k-1] = b1 x[k] + b0 x[k-1]
        return lfilter([b1, b0], [1.0, -a], x, axis=0, zi=zi)
    shape = x.shape
    x2 = np.ascontiguousarray(x).reshape(shape[0], -1)
    z = np.array(zi, float).reshape(-1)
    y = np.empty_like(x2)
    lowpass_loop(x2, float(a), float(b0), float(b1), z, y)
    return y.reshape(shape), z.reshape((1,) + shape[1:])


class FirstOrderFilter:
    """Stateful 1/(sigma s + 1) on a vector signal, stepping with the actual sample spacing.

    Parameters
    ----------
    sigma : float, s
    """

    def __init__(self, sigma: float):
        if not sigma > 0:
            raise ValueError("sigma must be positive")
        self.sigma = float(sigma)
        self._h = None
        self._c = None
        self.reset()

    def reset(self):
        self.xf = None
        self.x_prev = None

    def init(self, x):
        """Start at rest on ``x``; returns the filtered value (= ``x``)."""
        x = np.array(x, float)
        self.xf = x.copy()
        self.x_prev = x
        return self.xf

    def step(self, x, h: float):
        """Advance by ``h`` seconds to input ``x``; returns the filtered value."""
        if self.xf is None:
            return self.init(x)
        if h != self._h:
            self._h = h
            self._c = foh_coeffs(self.sigma, h)
        a, b0, b1 = self._c
        x = np.asarray(x, float)
        self.xf = lowpass_step(self.xf, self.x_prev, x, a, b0, b1)
        self.x_prev = x
        return self.xf

    def derivative(self, x):
        """s/(sigma s+1)[x] = (x - xf)/sigma after the last :meth:`step` with input ``x``."""
        return (np.asarray(x, float) - self.xf) / self.sigma


def lowpass_continuous_ramp(t, slope: float, sigma: float, x0: float = 0.0):
    """Exact continuous response of 1/(sigma s+1) to x = x0 + slope t, from rest on x0."""
    t = np.asarray(t, float)
    return x0 + slope * (t - sigma * (1.0 - np.exp(-t / sigma)))


def lowpass_continuous_sine(t, omega: float, sigma: float):
    """Exact continuous response of 1/(sigma s+1) to sin(omega t), from rest at 0."""
    t = np.asarray(t, float)
    wt = omega * sigma
    g = 1.0 / (1.0 + wt**2)
    return g * (np.sin(omega * t) - wt * np.cos(omega * t) + wt * np.exp(-t / sigma))
