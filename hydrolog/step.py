"""The per-sample interfaces shared by the simulator, open-loop replay and live mode.

Each of them drives the core the same way, once per sample period (docs/layers.md):

1. it builds one :class:`Sample` of what the rig measured (SI units);
2. it calls ``controller.step(sample)`` for the valve voltages (a :class:`Controller`);
3. it calls ``estimator.update(sample)`` for the payload estimate (an :class:`Estimator`),
   unless the controller carries that estimator and updates it inside its own step (DIARC's
   indirect part: ``controller.estimator``);
4. at the end of a log or run it calls ``estimator.finish()``, so that the estimate also
   learns from the samples still queued (the estimator learns in blocks).

These are structural protocols: :class:`hydrolog.control.pid.PIDController`,
:class:`hydrolog.control.diarc.DiarcController` and
:class:`hydrolog.estimation.PayloadEstimator` satisfy them without inheriting from them
(``isinstance(obj, Estimator)`` checks the members' presence).  This module sits below
``estimation`` and ``control`` so that both can use :class:`Sample` without importing each other.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class Sample:
    """One sample of what the rig measures.

    t : float, s
    q : ndarray, shape (n,), rad
    pa, pb : ndarray, shape (n,), Pa (cap side, rod side)
    qref : ndarray, shape (n,), rad (desired angle)
    ps : float or None, Pa (supply pressure, when measured)
    """

    t: float
    q: np.ndarray
    pa: np.ndarray
    pb: np.ndarray
    qref: np.ndarray
    ps: float | None = None


@runtime_checkable
class Controller(Protocol):
    """What the simulator, replay and live mode call."""

    name: str

    def reset(self) -> None:
        """Forget all state (filters, integrators, estimates)."""

    def step(self, sample: Sample) -> np.ndarray:
        """Valve voltages for this sample, shape (n,), V, saturated at the valves' limits."""

    def diagnostics(self) -> dict[str, np.ndarray | float]:
        """Internal signals of the last step (errors, estimates) for traces; may be empty."""


@runtime_checkable
class Estimator(Protocol):
    """A payload estimator, stepped once per sample beside (or inside) a controller.

    Its state after each call is read from its attributes (the trace columns ``m_hat``,
    ``m_lo``, ``m_hi``, ``theta_<name>`` and ``excitation``):

    m_hat : float, kg, the payload estimate (theta_1 of eq. 6)
    ci95 : (lo, hi), kg, its 95 % interval ((nan, nan) when the estimator gives none)
    theta_hat : ndarray, shape (17,), the parameter estimate in ``rig.arm.param_names`` order
        (SI units of each parameter: kg, N, N s, N m)
    excitation : float, 0..1, how well the data so far separate the payload from the other
        estimated parameters (nan when the estimator does not measure it)
    events : list of dicts with ``t`` (s) and ``kind`` (``"load_change"``), in time order
    """

    m_hat: float
    ci95: tuple[float, float]
    theta_hat: np.ndarray
    excitation: float
    events: list

    def reset(self) -> None:
        """Forget everything learnt: filters, gains, interval statistics, events."""

    def update(self, sample: Sample) -> Any:
        """Take one sample (only ``t``, ``q``, ``pa``, ``pb`` are used); a sample with NaN
        channels is skipped and the estimate held.  Returns the step's outputs (for
        :class:`hydrolog.estimation.PayloadEstimator` an ``EstimatorStep``), which callers
        may ignore: the attributes above hold the same state."""

    def finish(self) -> dict | None:
        """Learn from the samples still queued at the end of a log or run; returns a
        load-change event found there, or None."""


def warm_up(obj, rig, method: str, samples: int = 40) -> None:
    """Call ``method`` ("step" or "update") of a reset deep copy of ``obj`` on ``samples``
    synthetic samples of ``rig`` (a slow sine about mid-range, half the supply in both
    chambers), and throw the copy away.

    For the controller and the estimator whose steps are compiled (:mod:`hydrolog.compiled`):
    numba's cache is loaded, or on the first run after an install the code compiled, now rather
    than in a period that a watchdog times (``samples`` covers the estimator's warm-up and its
    first RLS block; docs/kernel.md, "Warm-up").
    """
    import copy

    twin = copy.deepcopy(obj)
    twin.reset()
    n = rig.n
    mid = np.array([(j.q_min + j.q_max) / 2 for j in rig.joints])
    ps = rig.hydraulics.supply_pressure
    half = np.full(n, ps / 2)
    for k in range(samples):
        t = k * rig.sample_time
        q = mid + 0.01 * np.sin(2.0 * t + np.arange(n))
        getattr(twin, method)(Sample(t=t, q=q, pa=half, pb=half, qref=mid, ps=ps))
