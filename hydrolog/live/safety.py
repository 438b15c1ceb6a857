"""Safety of the live loop: command saturation and rate limit, range checks of each sample.

Plain functions do the arithmetic (:func:`limit_command`, :func:`range_violation`);
:class:`Safety` holds the limits taken from the rig file and the live settings, and the
last command sent (for the rate limit).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydrolog.step import Sample


@dataclass(frozen=True)
class Limits:
    """Everything a sample and a command are checked against.

    q_lo, q_hi : ndarray (n,), rad, joint limits widened by the angle margin
    p_lo, p_hi : float, Pa, plausible pressure reading (sensor full scale less the margin)
    u_max : ndarray (n,), V, valve saturation (rig file)
    du_max : float, V per period, rate limit (rate_limit * sample_time)
    """

    q_lo: np.ndarray
    q_hi: np.ndarray
    p_lo: float
    p_hi: float
    u_max: np.ndarray
    du_max: float

    @classmethod
    def from_rig(cls, rig, safety) -> "Limits":
        fs = rig.sensors.pressure_max
        return cls(
            q_lo=np.array([j.q_min for j in rig.joints]) - safety.angle_margin,
            q_hi=np.array([j.q_max for j in rig.joints]) + safety.angle_margin,
            p_lo=-safety.pressure_margin * fs,
            p_hi=(1.0 - safety.pressure_margin) * fs,
            u_max=np.array([j.valve.u_max for j in rig.joints]),
            du_max=safety.rate_limit * rig.sample_time,
        )


def limit_command(u, u_prev, u_max, du_max):
    """Saturate at +-u_max, then limit the change from ``u_prev`` to +-du_max.

    Parameters
    ----------
    u, u_prev : ndarray (n,), V, wanted command and last command sent
    u_max : ndarray (n,), V; du_max : float, V per period

    Returns
    -------
    ndarray (n,), V, the command to send (non-finite entries become 0 V)
    """
    u = np.where(np.isfinite(u), u, 0.0)
    u = np.clip(u, -u_max, u_max)
    step = u - u_prev
    # within the rate limit the command passes bit for bit (no u_prev + (u - u_prev) rounding)
    return np.where(np.abs(step) <= du_max, u, u_prev + np.clip(step, -du_max, du_max))


def range_violation(sample: Sample, limits: Limits, names=None) -> str | None:
    """Why ``sample`` is out of range, or None.

    Angles outside the joint limits widened by the margin, pressures beyond the sensor's
    plausible range (clipped at full scale, or negative), or any non-finite value.
    """
    q, pa, pb = sample.q, sample.pa, sample.pb
    ps = limits.p_lo if sample.ps is None else sample.ps
    # the common case at once: every value inside its range (a NaN fails every comparison)
    if (((q >= limits.q_lo) & (q <= limits.q_hi)).all() and np.isfinite(sample.qref).all()
            and ((pa >= limits.p_lo) & (pa <= limits.p_hi) & (pb >= limits.p_lo) & (pb <= limits.p_hi)).all()
            and limits.p_lo <= ps <= limits.p_hi):
        return None
    n = len(sample.q)
    names = names or [f"j{i + 1}" for i in range(n)]
    for kind, arr in (("q", sample.q), ("pa", sample.pa), ("pb", sample.pb), ("qref", sample.qref)):
        bad = np.flatnonzero(~np.isfinite(arr))
        if len(bad):
            return f"{kind}{bad[0] + 1} has no value (sensor dropout or a NaN frame)"
    if sample.ps is not None and not np.isfinite(sample.ps):
        return "ps has no value (sensor dropout or a NaN frame)"
    for i in range(n):
        qi = sample.q[i]
        if qi < limits.q_lo[i] or qi > limits.q_hi[i]:
            return (f"angle q{i + 1} ({names[i]}) = {qi:.4f} rad is outside "
                    f"[{limits.q_lo[i]:.4f}, {limits.q_hi[i]:.4f}] (joint limits with margin)")
    for kind, arr in (("pa", sample.pa), ("pb", sample.pb)):
        for i in range(n):
            p = arr[i]
            if p < limits.p_lo or p > limits.p_hi:
                return (f"pressure {kind}{i + 1} = {p / 1e5:.1f} bar is outside "
                        f"[{limits.p_lo / 1e5:.1f}, {limits.p_hi / 1e5:.1f}] bar (sensor range)")
    if sample.ps is not None and not limits.p_lo <= sample.ps <= limits.p_hi:
        return (f"supply pressure ps = {sample.ps / 1e5:.1f} bar is outside "
                f"[{limits.p_lo / 1e5:.1f}, {limits.p_hi / 1e5:.1f}] bar (sensor range)")
    return None


class Safety:
    """The limits of one rig and the command state of the rate limiter.

    Parameters
    ----------
    rig : hydrolog.rig.Rig
    safety : hydrolog.live.config.SafetyConfig
    """

    def __init__(self, rig, safety):
        self.limits = Limits.from_rig(rig, safety)
        self.names = list(rig.joint_names)
        self.reset()

    def reset(self) -> None:
        self.u_prev = np.zeros(len(self.limits.u_max))

    def check(self, sample: Sample) -> str | None:
        """Why the sample must stop the loop, or None."""
        return range_violation(sample, self.limits, self.names)

    def limit(self, u) -> np.ndarray:
        """Saturated, rate-limited command (V, shape (n,)); remembers it as the last one sent."""
        self.u_prev = limit_command(np.asarray(u, float), self.u_prev, self.limits.u_max,
                                    self.limits.du_max)
        return self.u_prev.copy()
