"""DIARC's gain set of Table 1's form (k1, k2, k3, gamma1, gamma2), one type for both sources.

A set is read from a controller file (:func:`hydrolog.control.diarc.load_diarc_config`) or derived
from a rig file (:func:`hydrolog.control.tuning.derive_diarc`, docs/tuning.md); the controller
takes either as it stands.  It lives below both modules so that neither imports the other for it.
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
