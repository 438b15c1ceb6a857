"""Load-change detection from the force residual (eq. 37) that triggers the gain reset (eq. 38).

Eq. 37 takes the residual ``Delta F = F_L - F_nLda1`` of the measured force against the
force that the current estimate predicts, and eq. 38 resets ``Gamma_1`` when it leaves
``[F_Min, F_Max]``.  The paper leaves F_Min, F_Max as "known functions"; here (as in the
fault-detection literature: a residual, a smoothing, a threshold and a hold time) the
residual of all joints is projected on the payload's column, which turns it into kilograms:

    dm = (phi_t^T e) / (phi_t^T phi_t)        (e: weighted torque residual, phi_t: payload column)

so that one threshold fits every pose: ``dm`` is the payload change that best explains the
residual.  It is smoothed by a first-order filter (``tau``); a change is declared when
``|dm_f| > max(threshold_kg, threshold_rel * m_hat)`` for ``hold`` seconds, and no new
change is declared for ``refractory`` seconds after the start or the last change.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hydrolog.compiled import jit


@dataclass
class DetectorState:
    """dm_f : kg (smoothed payload residual); above : s spent above the threshold;
    quiet : s since the start or the last event."""

    dm_f: float = 0.0
    above: float = 0.0
    quiet: float = 0.0


def detect_scalar(dm_f: float, above: float, quiet: float, dm: float, dt: float, m_hat: float,
                  tau: float, threshold_kg: float, threshold_rel: float, hold: float,
                  refractory: float):
    """One detector step on the state as scalars (dm_f kg, above s, quiet s); the one source of
    :func:`detect_step` and of its compiled form :data:`detect_scalar_c`.

    Returns (dm_f, above, quiet, fired).
    """
    a = math.exp(-dt / tau)
    dm_f = a * dm_f + (1.0 - a) * dm
    quiet += dt
    thr = max(threshold_kg, threshold_rel * abs(m_hat))  # eq. 38: F_Min, F_Max
    if abs(dm_f) > thr:
        above += dt
    else:
        above = 0.0
    if above >= hold and quiet >= refractory:
        return 0.0, 0.0, 0.0, True
    return dm_f, above, quiet, False


detect_scalar_c = jit(detect_scalar)


def detect_step(state: DetectorState, dm: float, dt: float, m_hat: float, *, tau: float,
                threshold_kg: float, threshold_rel: float, hold: float,
                refractory: float) -> bool:
    """Advance the detector by one sample (textbook form); returns True on a load change.

    dm : kg, this sample's payload residual; dt : s since the previous sample; m_hat : kg.
    ``state`` is updated in place.
    """
    state.dm_f, state.above, state.quiet, fired = detect_scalar(
        state.dm_f, state.above, state.quiet, dm, dt, m_hat, tau, threshold_kg, threshold_rel,
        hold, refractory)
    return fired


class LoadChangeDetector:
    """Stateful wrapper of :func:`detect_step` with the settings of an EstimatorConfig."""

    def __init__(self, tau: float, threshold_kg: float, threshold_rel: float, hold: float,
                 refractory: float):
        self.kw = dict(tau=tau, threshold_kg=threshold_kg, threshold_rel=threshold_rel,
                       hold=hold, refractory=refractory)
        self.reset()

    @classmethod
    def from_config(cls, cfg) -> "LoadChangeDetector":
        return cls(cfg.detect_tau, cfg.detect_threshold_kg, cfg.detect_threshold_rel,
                   cfg.detect_hold, cfg.detect_refractory)

    def reset(self):
        self.state = DetectorState()

    def hold_off(self):
        """Restart the refractory period (after a gap, when residuals are not trustworthy)."""
        self.state.quiet = 0.0
        self.state.above = 0.0
        self.state.dm_f = 0.0

    def step(self, dm: float, dt: float, m_hat: float) -> bool:
        return detect_step(self.state, dm, dt, m_hat, **self.kw)
