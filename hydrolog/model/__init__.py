"""The rig model: kinematics and rigid-body dynamics (eq. 1, 3, 6-7), actuator geometry
(eq. 2) and hydraulics (eq. 4-5).  Pure numerics: numpy arrays in, numpy arrays out."""

from hydrolog.model.actuators import ActuatorSet
from hydrolog.model.dynamics import Arm

__all__ = ["Arm", "ActuatorSet"]
