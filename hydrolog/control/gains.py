"""The controllers' gain sets, one type each for both sources: DIARC's of Table 1's form (k1, k2,
k3, gamma1, gamma2) and PID's (C1).

A set is read from a controller file (:func:`hydrolog.control.diarc.load_diarc_config`,
:func:`hydrolog.control.pid.load_pid_gains`) or derived from a rig file
(:func:`hydrolog.control.tuning.derive_diarc`, ``derive_pid``, docs/tuning.md); the controller
takes either as it stands.  They live below those modules so that neither imports the other for them.
"""

from __future__ import annotations

from dataclasses import dataclass

#: the gain fields, in the order of Table 1 and of a diarc.toml gain table
GAIN_NAMES = ("k1", "k2", "k3", "gamma1", "gamma2")


@dataclass(frozen=True)
class DiarcGains:
    """One gain set, each field shape (4,): k1 (1/s, eq. 11), k2 (N m s/rad, eq. 15),
    k3 (1/s, the rate form of recipes/controllers/diarc.toml, eq. 21), gamma1 (N m/rad, eq. 25),
    gamma2 (m^2/(s^2 N), eq. 25)."""

    k1: tuple[float, ...]
    k2: tuple[float, ...]
    k3: tuple[float, ...]
    gamma1: tuple[float, ...]
    gamma2: tuple[float, ...]


@dataclass(frozen=True)
class PIDGains:
    """PID gains per joint, each a tuple of 4.

    kp : V/rad;  ki : V/(rad s);  kd : V s/rad;  kff : V s/rad (on the reference velocity);
    i_max : V (bound of the integral's contribution);  deriv_tau : s (derivative low-pass)
    """

    kp: tuple[float, ...]
    ki: tuple[float, ...]
    kd: tuple[float, ...]
    kff: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    i_max: tuple[float, ...] = (5.0, 5.0, 5.0, 5.0)
    deriv_tau: float = 0.05
