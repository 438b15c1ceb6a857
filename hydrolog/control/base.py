"""The one step interface shared by every controller, and the registry of controllers.

The simulator, open-loop replay and live mode all drive a controller the same way: one
:class:`Sample` per sample period in, one valve-voltage vector out.  A controller sees only
what a log records (angles, pressures, the desired angle); it differentiates the reference
and estimates velocities itself, so that replaying a recorded log reproduces its commands.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from hydrolog.errors import ControlError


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


class Controller(Protocol):
    """What the simulator, replay and live mode call."""

    name: str

    def reset(self) -> None:
        """Forget all state (filters, integrators, estimates)."""

    def step(self, sample: Sample) -> np.ndarray:
        """Valve voltages for this sample, shape (n,), V, saturated at the valves' limits."""

    def diagnostics(self) -> dict[str, np.ndarray | float]:
        """Internal signals of the last step (errors, estimates) for traces; may be empty."""


#: name -> "module:factory"; a factory takes (rig, **options) and returns a Controller
CONTROLLERS: dict[str, str] = {
    "pid": "hydrolog.control.pid:make_pid",
    "diarc": "hydrolog.control.diarc:make_diarc",
    "diarc-noload": "hydrolog.control.diarc:make_diarc_noload",
}
#: the one default controller of every command and function: the paper's DIARC (C2)
DEFAULT_CONTROLLER = "diarc"


def controller_for(extra, name: str | None = None) -> str:
    """``name``, else the controller a log's metadata ``extra`` names (the one that recorded
    it), else :data:`DEFAULT_CONTROLLER`."""
    return name or (extra or {}).get("controller") or DEFAULT_CONTROLLER


def make_controller(name: str, rig, **options) -> Controller:
    """Build controller ``name`` (``pid``, ``diarc`` or ``diarc-noload``) for ``rig``."""
    if name not in CONTROLLERS:
        raise ControlError(f"unknown controller '{name}'; choose one of {', '.join(CONTROLLERS)}")
    mod, attr = CONTROLLERS[name].split(":")
    try:
        factory = getattr(importlib.import_module(mod), attr)
    except (ImportError, AttributeError) as err:
        raise ControlError(f"controller '{name}' is not available in this build: {err}") from err
    return factory(rig, **options)
