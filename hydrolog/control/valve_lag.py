"""Valve-lag compensation: drive each valve's spool as if its first-order lag were ``ratio`` times faster.

The paper's law (eq. 5, 21) commands the spool position it wants, as if the spool followed at
once; the rig file gives each valve's spool lag ``valve.time_constant`` tau_v (the plant's spool is
that first-order lag of the command, hydrolog.sim.plant).  On a joint whose force loop is bound by
the valve (omega_3 = omega_v, docs/tuning.md) that lag is the loop's slowest pole.  Over one sample
period dt with the command held (zero-order hold) the spool moves

    x_(k+1) = x_k + a_v (c_k - x_k),      a_v = 1 - exp(-dt / tau_v),

so the command

    c_k = x_k + (a_f / a_v) (u_k - x_k),  a_f = 1 - exp(-dt / tau_f),  tau_f = tau_v / ratio,

moves it as a lag tau_f would towards the law's u_k: x_(k+1) = x_k + a_f (u_k - x_k).  x_k is the
spool as this model of it predicts from the commands sent (clipped to +-u_max, so a saturated
command is what the model integrates: no wind-up).  Its gain on a change of u is a_f / a_v <= 1 / a_v
(``ratio`` -> inf: the one-step deadbeat inverse); ``ratio`` = 1 sends u unchanged.  A stated lag
that is off by 30-40 % keeps most of the gain (docs/drawn-rigs.md, "The valves' spool lag").

Plain function :func:`valve_lead_update` (the numpy form) and a small class
:class:`ValveLagCompensator` that keeps x_k and runs the same step per joint, compiled by numba when
it imports (:mod:`hydrolog.compiled`); tests/control/test_valve_lag.py checks one against the other
and both against the spool's own lag.
"""

from __future__ import annotations

import math

import numpy as np

from hydrolog.compiled import jit


def valve_lead_update(x, u, dt: float, tau_v, ratio: float, u_max):
    """One sample of the compensation.

    Parameters
    ----------
    x : ndarray, shape (n,), V: the predicted spool position at the start of the step
    u : ndarray, shape (n,), V: the law's command (the spool position it wants)
    dt : s, this step's period;  tau_v : ndarray, shape (n,), s: each spool's lag
    ratio : tau_v / tau_f (>= 1);  u_max : ndarray or float, V: the command's limit

    Returns
    -------
    (c, x_next) : the command to send, shape (n,), V, clipped to +-u_max; and the spool position
    it gives at the end of the step, V
    """
    x = np.asarray(x, float)
    u = np.asarray(u, float)
    tau_v = np.asarray(tau_v, float)
    a_v = -np.expm1(-dt / tau_v)
    a_f = -np.expm1(-dt * ratio / tau_v)
    c = np.clip(x + (a_f / a_v) * (u - x), -np.asarray(u_max, float), np.asarray(u_max, float))
    return c, x + a_v * (c - x)


def _lead_step(x, u, dt, tau_v, ratio, u_max, c):
    """:func:`valve_lead_update` per joint on floats, in place: ``c`` receives the command and ``x``
    the spool at the step's end (compiled as ``lead_step_c``; the class's per-sample form)."""
    for j in range(x.shape[0]):
        a_v = -math.expm1(-dt / tau_v[j])
        a_f = -math.expm1(-dt * ratio / tau_v[j])
        cj = x[j] + (a_f / a_v) * (u[j] - x[j])
        cj = min(max(cj, -u_max[j]), u_max[j])
        c[j] = cj
        x[j] = x[j] + a_v * (cj - x[j])


lead_step_c = jit(_lead_step)


class ValveLagCompensator:
    """Keeps the predicted spool positions and applies :func:`valve_lead_update` each sample.

    Parameters
    ----------
    tau_v : ndarray, shape (n,), s;  ratio : tau_v / tau_f;  u_max : ndarray, shape (n,), V
    """

    def __init__(self, tau_v, ratio: float, u_max):
        self.tau_v = np.ascontiguousarray(tau_v, float)
        self.ratio = float(ratio)
        self.u_max = np.ascontiguousarray(np.broadcast_to(np.asarray(u_max, float), self.tau_v.shape))
        self.reset()

    def reset(self) -> None:
        self.x = np.zeros(self.tau_v.shape)

    def update(self, u, dt: float) -> np.ndarray:
        """The command for the law's ``u`` (V) over a step of ``dt`` (s)."""
        c = np.empty_like(self.x)
        lead_step_c(self.x, np.ascontiguousarray(u, float), float(dt), self.tau_v, self.ratio, self.u_max, c)
        return c

    def hold(self, c, dt: float) -> None:
        """The spool model over a step in which command ``c`` (V) was held as it was (a sample the
        controller could not use): the spool keeps moving towards it."""
        _, self.x = valve_lead_update(self.x, c, dt, self.tau_v, 1.0, self.u_max)  # ratio 1: c as it is
