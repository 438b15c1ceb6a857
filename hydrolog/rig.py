"""Rig description: frozen dataclasses read from ``recipes/rigs/*.toml`` in one place.

A :class:`Rig` holds every number of the reference rig (links, actuators, valves,
hydraulics, sensors).  The core model is built from it (``rig.arm``, ``rig.actuators``);
nothing else reads the TOML file.  Units are SI throughout.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

from hydrolog.errors import ConfigError
from hydrolog.model.actuators import ActuatorSet
from hydrolog.model.dynamics import Arm
from hydrolog.recipes import RECIPES, read_toml  # noqa: F401 (RECIPES re-exported)


@dataclass(frozen=True)
class Link:
    """A link as a uniform rod (paper section 2.1: centroid at the link's middle).

    length : m, joint axis to next joint axis (for link 1: horizontal offset of joint 2)
    mass : kg
    radius : m, rod radius, only for the rotational inertia (a solid cylinder)
    """

    length: float
    mass: float
    radius: float


@dataclass(frozen=True)
class Actuator:
    """A single-rod cylinder on a triangle mount, or a rotary actuator (joint 1).

    Cylinder: pin-to-pin length ``l(q) = sqrt(a^2 + b^2 - 2 a b cos(q + phi0))``.
    Rotary: an equivalent cylinder of lever ``lever`` (m/rad), ``l(q) = l_retracted + stroke/2 + lever q``.
    """

    kind: str  # "cylinder" or "rotary"
    bore: float  # m, piston diameter (cylinder) / equivalent piston diameter (rotary)
    rod: float  # m, rod diameter; 0 for a symmetric rotary actuator
    stroke: float  # m, usable piston travel
    l_retracted: float  # m, pin-to-pin length with the piston at x = 0
    dead_volume_a: float  # m^3, cap-side hose and port volume
    dead_volume_b: float  # m^3, rod-side hose and port volume
    a: float = 0.0  # m, joint axis to base pin (cylinder)
    b: float = 0.0  # m, joint axis to rod pin (cylinder)
    phi0: float = 0.0  # rad, mount angle offset (cylinder)
    lever: float = 0.0  # m/rad (rotary)
    leakage: float = 0.0  # m^3/(s Pa), internal leakage across the piston


@dataclass(frozen=True)
class Valve:
    """Proportional 4/3 valve with critical centre, eq. 5.

    rated_flow : m^3/s at ``u_max`` and ``rated_dp`` total drop (two lands)
    time_constant : s, first-order spool lag
    """

    rated_flow: float
    rated_dp: float
    u_max: float
    time_constant: float

    @property
    def kq(self) -> float:
        """Flow gain per land, m^3/(s V sqrt(Pa)): Q = kq u sqrt(dp_land)."""
        return self.rated_flow / (self.u_max * (self.rated_dp / 2.0) ** 0.5)


@dataclass(frozen=True)
class Friction:
    """Joint-level friction of eq. 1 and the constant offset D1c of eq. 6.

    coulomb : N m; viscous : N m s/rad; offset : N m
    """

    coulomb: float
    viscous: float
    offset: float = 0.0


@dataclass(frozen=True)
class Joint:
    name: str
    q_min: float  # rad
    q_max: float  # rad
    link: Link
    actuator: Actuator
    valve: Valve
    friction: Friction


@dataclass(frozen=True)
class Hydraulics:
    bulk_modulus: float  # Pa
    supply_pressure: float  # Pa, relief cracking pressure = working supply pressure
    tank_pressure: float  # Pa, return line
    pump_flow: float  # m^3/s, fixed-displacement pump
    relief_gain: float  # m^3/(s Pa) above cracking pressure
    line_volume: float  # m^3, pump-to-valves volume (hoses, filter)
    #: V, the valves' spool overlap (deadband of the command) as their datasheet states it, one
    #: figure for the rig's valves; the real valves lie within ``tolerances.valve_deadband`` of it.
    #: None: the file states none (the controller then keeps its config's ``deadband_comp``,
    #: docs/tuning.md)
    valve_deadband: float | None = None


@dataclass(frozen=True)
class Sensors:
    angle_bits: int  # bits per turn
    angle_noise: float  # rad, 1 sigma
    pressure_max: float  # Pa, full scale
    pressure_bits: int  # ADC bits over full scale
    pressure_noise: float  # Pa, 1 sigma

    @property
    def angle_step(self) -> float:
        """rad, one step of the angle sensor: a turn over 2^angle_bits."""
        return 2.0 * math.pi / 2**self.angle_bits

    @property
    def pressure_step(self) -> float:
        """Pa, one step of the pressure ADC: full scale over 2^pressure_bits."""
        return self.pressure_max / 2**self.pressure_bits


@dataclass(frozen=True)
class Plant:
    """How the physical rig differs from the model (used only by the simulator).

    valve_deadband : V, the simulated valves' own overlap on every rig seed (the shipped rig
        files pin it at their stated ``hydraulics.valve_deadband``, so that their simulated logs
        stay as they were).  None: the simulator draws it per rig seed within
        ``tolerances.valve_deadband`` of the stated figure (hydrolog.sim.perturb).
    spool_lag_scale : the simulated spools' lag over the stated ``valve.time_constant``, every valve
        and rig seed (the shipped rig files pin it at 1, so that their simulated logs stay as they
        were).  None: the simulator draws each valve's per rig seed within
        ``tolerances.valve_time_constant``.
    """

    stribeck_ratio: float  # static / Coulomb friction
    stribeck_velocity: float  # m/s at the cylinder
    stiction_velocity: float  # m/s, smoothing width of sign(v)
    valve_deadband: float | None = None  # V
    spool_lag_scale: float | None = None


@dataclass(frozen=True)
class Tolerances:
    """How far the physical machine may lie from this file's values (``[tolerances]``).

    Relative half-widths of a uniform spread (0.1 = the true value is within +-10 % of the
    file's): what the estimator cannot take from the file as exact.  An uncalibrated file's
    payload interval includes the payload error these imply (docs/verdicts.md), and the model
    fit check allows the torque error they imply.  A calibrated file (``calibration`` set)
    has had the link masses and friction (and, from a log with the valve commands, the valves'
    flow gains and overlap) identified on the machine; its tolerances are then not propagated.
    The defaults are docs/design.md's spread of a lab arm around its drawings (the simulator
    draws its physical rig from the same figures: hydrolog.sim.perturb).

    link_mass : link masses (and so their gravity and inertia columns)
    link_inertia : link rotational inertias about their centroids
    friction : Coulomb and viscous friction
    bulk_modulus : oil bulk modulus
    valve_flow : valve flow gains (rated flow)
    valve_deadband : the valves' spool overlap (``hydraulics.valve_deadband``)
    valve_time_constant : the valves' spool lags (``valve.time_constant``): a datasheet's bandwidth
        holds at one amplitude, supply pressure and oil temperature
    offset : N m, absolute half-width of the constant torque offsets D1c (0: the file's
        offsets are exact; pressure sensors with an uncalibrated zero need a figure here)
    """

    link_mass: float = 0.10
    link_inertia: float = 0.10
    friction: float = 0.30
    bulk_modulus: float = 0.20
    valve_flow: float = 0.10
    offset: float = 0.0
    #: +-20 %: a proportional valve's overlap from its datasheet (machining and spool-centring spread)
    valve_deadband: float = 0.20
    #: +-20 %: a proportional valve's spool lag against its datasheet's (amplitude, pressure, temperature)
    valve_time_constant: float = 0.20


@dataclass(frozen=True)
class Rig:
    name: str
    sample_time: float  # s
    gravity: float  # m/s^2
    base_height: float  # m, joint 2's axis above the base
    load_distance: float  # m, load point past joint 4 along link 4
    payload_max: float  # kg, upper bound of the payload's projection (eq. 36)
    joints: tuple[Joint, ...]
    hydraulics: Hydraulics
    sensors: Sensors
    plant: Plant
    source: str = ""
    #: the log this rig file was calibrated on (``hydrolog calibrate``); "" for a nominal file
    calibration: str = ""
    #: how far the machine may lie from the values above (absent table: the defaults)
    tolerances: Tolerances = Tolerances()

    @property
    def n(self) -> int:
        return len(self.joints)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @cached_property
    def arm(self):
        """The rigid-body model (eq. 1, 3, 6-7) of this rig."""
        return Arm.from_rig(self)

    @cached_property
    def actuators(self):
        """Actuator geometry l(q), mu(q) and areas, vectorised over joints (eq. 2)."""
        return ActuatorSet.from_rig(self)

    def replace(self, **changes) -> "Rig":
        return dataclasses.replace(self, **changes)


# ---------------------------------------------------------------- loading


def build_dataclass(cls, data: Any, where: str, path: str):
    """Build dataclass ``cls`` from a TOML table, naming the key on any error."""
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: '{where or 'top level'}' must be a table")
    hints = typing.get_type_hints(cls)
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ConfigError(f"{path}: unknown key '{_join(where, unknown[0])}'")
    kwargs = {}
    for f in dataclasses.fields(cls):
        key = _join(where, f.name)
        if f.name not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ConfigError(f"{path}: missing key '{key}'")
            continue
        kwargs[f.name] = _convert(hints[f.name], data[f.name], key, path)
    return cls(**kwargs)


def _join(where: str, name: str) -> str:
    return f"{where}.{name}" if where else name


def _convert(tp, value, key, path):
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        return build_dataclass(tp, value, key, path)
    if origin is tuple:
        (inner, _) = typing.get_args(tp)
        if not isinstance(value, list):
            raise ConfigError(f"{path}: '{key}' must be an array")
        return tuple(_convert(inner, v, f"{key}[{i}]", path) for i, v in enumerate(value))
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{path}: '{key}' must be a number, got {value!r}")
        v = float(value)
        if v != v:
            raise ConfigError(f"{path}: '{key}' is NaN")
        return v
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{path}: '{key}' must be an integer, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{path}: '{key}' must be a string, got {value!r}")
        return value
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return _convert(args[0], value, key, path) if len(args) == 1 else value  # Optional[X]: as X
    return value


def _validate(rig: Rig, path: str) -> None:
    def bad(key, why):
        raise ConfigError(f"{path}: '{key}' {why}")

    for name in ("sample_time", "gravity", "load_distance", "payload_max"):
        if getattr(rig, name) <= 0:
            bad(name, "must be positive")
    if rig.n != 4:
        bad("joints", f"must list 4 joints (a yaw joint and three pitch joints), got {rig.n}")
    for i, j in enumerate(rig.joints):
        w = f"joints[{i}]"
        if not j.q_min < j.q_max:
            bad(f"{w}.q_min", "must be below q_max")
        for k in ("length", "mass", "radius"):
            if getattr(j.link, k) <= 0:
                bad(f"{w}.link.{k}", "must be positive")
        act = j.actuator
        if act.kind not in ("cylinder", "rotary"):
            bad(f"{w}.actuator.kind", f"must be 'cylinder' or 'rotary', got {act.kind!r}")
        for k in ("bore", "stroke", "l_retracted", "dead_volume_a", "dead_volume_b"):
            if getattr(act, k) <= 0:
                bad(f"{w}.actuator.{k}", "must be positive")
        if not 0 <= act.rod < act.bore:
            bad(f"{w}.actuator.rod", "must be in [0, bore)")
        if act.kind == "cylinder" and (act.a <= 0 or act.b <= 0):
            bad(f"{w}.actuator.a", "and b must be positive for a cylinder")
        if act.kind == "rotary" and act.lever <= 0:
            bad(f"{w}.actuator.lever", "must be positive for a rotary actuator")
        for k in ("rated_flow", "rated_dp", "u_max", "time_constant"):
            if getattr(j.valve, k) <= 0:
                bad(f"{w}.valve.{k}", "must be positive")
    for k in ("link_mass", "link_inertia", "friction", "bulk_modulus", "valve_flow", "offset", "valve_deadband",
              "valve_time_constant"):
        v = getattr(rig.tolerances, k)
        if not (0 <= v < (float("inf") if k == "offset" else 1.0)):
            bad(f"tolerances.{k}", "must be >= 0" + ("" if k == "offset" else " and below 1 (a relative half-width)"))
    h = rig.hydraulics
    for k in ("bulk_modulus", "supply_pressure", "pump_flow", "relief_gain", "line_volume"):
        if getattr(h, k) <= 0:
            bad(f"hydraulics.{k}", "must be positive")
    if not 0 <= h.tank_pressure < h.supply_pressure:
        bad("hydraulics.tank_pressure", "must be in [0, supply_pressure)")
    u_max = min(j.valve.u_max for j in rig.joints)
    for key, v in (("hydraulics.valve_deadband", h.valve_deadband), ("plant.valve_deadband", rig.plant.valve_deadband)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 <= v < u_max):
            bad(key, f"must be a voltage in [0, u_max = {u_max:g}) V, got {v!r}")
    sl = rig.plant.spool_lag_scale
    if sl is not None and (isinstance(sl, bool) or not isinstance(sl, (int, float)) or not 0 < sl < math.inf):
        bad("plant.spool_lag_scale", f"must be a positive number, got {sl!r}")
    # every joint's range must fit in its actuator's stroke
    acts = ActuatorSet.from_rig(rig)
    import numpy as np

    for qq, end in ((np.array([j.q_min for j in rig.joints]), "q_min"),
                    (np.array([j.q_max for j in rig.joints]), "q_max")):
        x = acts.piston_position(qq)
        mu = acts.mu(qq)
        for i, j in enumerate(rig.joints):
            if not (0.0 <= x[i] <= j.actuator.stroke):
                bad(f"joints[{i}].{end}", f"puts the piston at {x[i]:.4f} m, outside the stroke [0, {j.actuator.stroke}]")
            if mu[i] <= 0:
                bad(f"joints[{i}].actuator.phi0", f"gives a non-positive moment arm at {end}")


def load_rig(path: str | Path) -> Rig:
    """Read a rig file.

    Parameters
    ----------
    path : str or Path
        A TOML file, or the name of one in ``recipes/rigs`` (``"lab4dof"``).

    Raises
    ------
    ConfigError
        The file is missing, is not TOML, or lacks a key (the message names it).
    """
    data, p = read_toml(path, "rigs", "rig file")
    data = dict(data)
    data.setdefault("source", str(p))
    rig = build_dataclass(Rig, data, "", str(p))
    _validate(rig, str(p))
    return rig


def rig_to_toml(rig: Rig, header: str = "", notes: dict[str, str] | None = None) -> str:
    """Serialise a rig back to TOML (used by ``hydrolog calibrate``).

    notes : comments put after values, keyed by the value's path (``"joints[1].link.mass"``,
        ``"hydraulics.valve_deadband"``), e.g. whether a calibration determined it
    """
    notes = notes or {}
    lines = [f"# {ln}" for ln in header.splitlines()] if header else []
    d = dataclasses.asdict(rig)
    d.pop("source", None)
    if not d.get("calibration"):
        d.pop("calibration", None)
    joints = d.pop("joints")

    def val(v):
        if isinstance(v, str):
            return '"' + v.replace('\\', '\\\\').replace('"', '\\"') + '"'
        if isinstance(v, bool):
            return "true" if v else "false"
        return repr(float(v)) if isinstance(v, float) else repr(v)

    tables = {k: v for k, v in d.items() if isinstance(v, dict)}
    for k, v in d.items():
        if not isinstance(v, dict):
            lines.append(f"{k} = {val(v)}")
    for k, v in tables.items():
        lines.append(f"\n[{k}]")
        lines += [f"{kk} = {val(vv)}" + (f"  # {notes[k + '.' + kk]}" if f"{k}.{kk}" in notes else "")
                  for kk, vv in v.items() if vv is not None]  # None: not stated
    for i, j in enumerate(joints):
        lines.append("\n[[joints]]")
        subs = {k: v for k, v in j.items() if isinstance(v, dict)}
        lines += [f"{k} = {val(v)}" for k, v in j.items() if not isinstance(v, dict)]
        for k, v in subs.items():
            lines.append(f"[joints.{k}]")
            for kk, vv in v.items():
                note = notes.get(f"joints[{i}].{k}.{kk}")
                lines.append(f"{kk} = {val(vv)}" + (f"  # {note}" if note else ""))
    return "\n".join(lines) + "\n"
