"""Controllers behind one step interface: PID (C1), DIARC (C2), DIARC without load (C3)."""

from hydrolog.control.base import CONTROLLERS, Controller, Sample, make_controller

__all__ = ["CONTROLLERS", "Controller", "Sample", "make_controller"]
