"""Point-to-point reference trajectories (paper Fig. 3 style) and load schedules.

A P2P trajectory visits waypoints in turn: at each waypoint it dwells, then moves to the
next one along a quintic minimum-jerk segment (zero velocity and acceleration at both ends):

    s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5,   q = q_k + (q_{k+1} - q_k) s((t - t_k) / T_k).

A cyclic trajectory returns to the first waypoint and repeats; otherwise it holds the last.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def min_jerk(tau):
    """Quintic s(tau), s'(tau), s''(tau) for tau in [0, 1] (clipped outside), each shape of tau."""
    t = np.clip(tau, 0.0, 1.0)
    s = t**3 * (10 - 15 * t + 6 * t**2)
    ds = 30 * t**2 * (1 - t) ** 2
    dds = 60 * t * (1 - t) * (1 - 2 * t)
    return s, ds, dds


@dataclass(frozen=True)
class P2P:
    """A point-to-point trajectory.

    waypoints : ndarray, shape (K, n), rad
    move_time : ndarray, shape (K,), s: time to move from waypoint k to the next
    dwell : ndarray, shape (K,), s: time spent at waypoint k before that move
    cyclic : bool: after the last waypoint move back to the first and repeat (K moves per
        cycle); otherwise K - 1 moves, then hold the last waypoint
    """

    waypoints: np.ndarray
    move_time: np.ndarray
    dwell: np.ndarray
    cyclic: bool = True

    def _segments(self):
        K = len(self.waypoints)
        nmoves = K if self.cyclic else K - 1
        q0 = self.waypoints[np.arange(nmoves)]
        q1 = self.waypoints[(np.arange(nmoves) + 1) % K]
        d = self.dwell[:nmoves]
        T = self.move_time[:nmoves]
        start = np.concatenate([[0.0], np.cumsum(d + T)[:-1]])  # each dwell starts here
        return q0, q1, start + d, T, float(np.sum(d + T))

    @property
    def period(self) -> float:
        """s: length of one cycle (all dwells and moves)."""
        return self._segments()[-1]

    def evaluate(self, t):
        """Reference position, velocity and acceleration at times ``t``.

        Parameters
        ----------
        t : ndarray, shape (N,), s

        Returns
        -------
        q, qd, qdd : ndarray, shape (N, n): rad, rad/s, rad/s^2
        """
        t = np.atleast_1d(np.asarray(t, float))
        q0, q1, t_move, T, period = self._segments()
        if self.cyclic:
            tc = np.mod(t, period)
        else:
            tc = t
        # the segment whose dwell started last before tc
        k = np.searchsorted(_dwell_starts(t_move, T), tc, side="right") - 1
        k = np.clip(k, 0, len(T) - 1)
        tau = (tc - t_move[k]) / T[k]
        s, ds, dds = min_jerk(tau)
        dq = q1[k] - q0[k]
        inside = ((tau >= 0) & (tau <= 1))[:, None]
        q = q0[k] + dq * s[:, None]
        qd = np.where(inside, dq * (ds / T[k])[:, None], 0.0)
        qdd = np.where(inside, dq * (dds / T[k] ** 2)[:, None], 0.0)
        return q, qd, qdd


def _dwell_starts(t_move, T):
    """s: when each segment's dwell starts, given each move's start and length."""
    ends = t_move + T
    return np.concatenate([[0.0], ends[:-1]])


@dataclass(frozen=True)
class LoadSchedule:
    """Payload over time: ``times[i] <= t < times[i+1]`` carries ``masses[i]``.

    times : ndarray, shape (K,), s (times[0] = 0, increasing);  masses : ndarray, shape (K,), kg
    """

    times: np.ndarray
    masses: np.ndarray

    @classmethod
    def constant(cls, mass: float) -> "LoadSchedule":
        return cls(np.array([0.0]), np.array([float(mass)]))

    @classmethod
    def from_pairs(cls, pairs) -> "LoadSchedule":
        """From ``[(t, kg), ...]`` sorted by t; before the first time the first mass holds."""
        arr = np.asarray(pairs, float).reshape(-1, 2)
        times = arr[:, 0].copy()
        times[0] = min(times[0], 0.0)
        return cls(times, arr[:, 1].copy())

    def mass_at(self, t):
        """Payload at times ``t`` (scalar or array), kg."""
        k = np.searchsorted(self.times, t, side="right") - 1
        return self.masses[np.clip(k, 0, len(self.masses) - 1)]

    def pairs(self) -> list[list[float]]:
        return [[float(a), float(b)] for a, b in zip(self.times, self.masses)]


def supply_demand(rig, q, qd):
    """Supply flow a trajectory needs, m^3/s, shape (N,): sum over cylinders of the filling
    chamber's area x piston speed (cap side extending, rod side retracting), no leakage.

    q, qd : ndarray, shape (N, n), rad and rad/s
    """
    acts = rig.actuators
    xdot = acts.mu(q) * qd  # ActuatorSet broadcasts over the leading axis
    area = np.where(xdot >= 0, acts.area_a, acts.area_b)
    return np.sum(area * np.abs(xdot), axis=1)
