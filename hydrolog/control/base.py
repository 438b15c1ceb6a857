"""The registry of controllers behind the one step interface (:mod:`hydrolog.step`).

The simulator, open-loop replay and live mode all drive a controller the same way: one
:class:`~hydrolog.step.Sample` per sample period in, one valve-voltage vector out
(:class:`~hydrolog.step.Controller`).  A controller sees only what a log records (angles,
pressures, the desired angle); it differentiates the reference and estimates velocities
itself, so that replaying a recorded log reproduces its commands.
"""

from __future__ import annotations

import importlib

from hydrolog.errors import ControlError
from hydrolog.step import Controller, Sample

__all__ = ["CONTROLLERS", "DEFAULT_CONTROLLER", "Controller", "Sample", "controller_for", "make_controller"]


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
