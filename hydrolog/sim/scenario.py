"""Scenarios: frozen dataclasses read from ``recipes/scenarios/*.toml`` in one place.

A scenario file::

    name = "paper_p2p"
    description = "..."
    duration = 120.0                 # s
    load_schedule = [[0.0, 0.0]]     # [t s, kg] pairs: the payload from t on
    payload_radius = 0.0             # m: the payload as a sphere (0: a point mass)
    dropout_rate = 0.0               # fraction of samples lost (NaN rows)
    time_jitter = 0.0                # s, 1 sigma of the recorded time stamps
    [trajectory]
    waypoints_deg = [[0, 20, -60, 10], ...]   # deg, one row per waypoint
    move_time = 2.5                  # s, one number or one per waypoint
    dwell = 1.0                      # s, one number or one per waypoint
    cyclic = true

Angles are written in degrees for the reader (the key says so) and turned into rad here.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hydrolog.errors import ConfigError
from hydrolog.recipes import read_toml
from hydrolog.sim.trajectory import P2P, LoadSchedule, supply_demand

#: the scenarios that ship in recipes/scenarios
SCENARIO_NAMES = ("paper_p2p", "handling", "load_steps", "load_switch", "paper_sim")


@dataclass(frozen=True)
class Scenario:
    """One simulated experiment.

    name, description : str;  duration : s;  trajectory : P2P;  load : LoadSchedule;
    payload_radius : m;  dropout_rate : 1 (0..1);  time_jitter : s;  source : file read
    """

    name: str
    description: str
    duration: float
    trajectory: P2P
    load: LoadSchedule
    payload_radius: float = 0.0
    dropout_rate: float = 0.0
    time_jitter: float = 0.0
    source: str = ""


_TOP = {"name", "description", "duration", "load_schedule", "payload_radius", "dropout_rate",
        "time_jitter", "trajectory"}
_TRAJ = {"waypoints_deg", "move_time", "dwell", "cyclic"}


def _number(d, key, where, path, default=None, minimum=None):
    if key not in d:
        if default is None:
            raise ConfigError(f"{path}: missing key '{where}{key}'")
        return default
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or v != v:
        raise ConfigError(f"{path}: '{where}{key}' must be a number, got {v!r}")
    if minimum is not None and v < minimum:
        raise ConfigError(f"{path}: '{where}{key}' must be >= {minimum}, got {v}")
    return float(v)


def _per_waypoint(d, key, K, path):
    v = d.get(key)
    if v is None:
        raise ConfigError(f"{path}: missing key 'trajectory.{key}'")
    arr = np.atleast_1d(np.asarray(v, dtype=object))
    try:
        arr = arr.astype(float)
    except (TypeError, ValueError):
        raise ConfigError(f"{path}: 'trajectory.{key}' must be a number or a list of numbers") from None
    if arr.size == 1:
        arr = np.full(K, arr[0])
    if arr.shape != (K,):
        raise ConfigError(f"{path}: 'trajectory.{key}' must have one value per waypoint ({K}), got {arr.size}")
    return arr


def scenario_from_dict(data: dict, path: str = "scenario") -> Scenario:
    """Build a Scenario from a parsed TOML table, naming any bad or unknown key."""
    unknown = sorted(set(data) - _TOP)
    if unknown:
        raise ConfigError(f"{path}: unknown key '{unknown[0]}'")
    name = data.get("name", Path(path).stem)
    if not isinstance(name, str):
        raise ConfigError(f"{path}: 'name' must be a string")
    desc = data.get("description", "")
    duration = _number(data, "duration", "", path)
    if duration <= 0:
        raise ConfigError(f"{path}: 'duration' must be positive, got {duration}")
    tr = data.get("trajectory")
    if not isinstance(tr, dict):
        raise ConfigError(f"{path}: missing table '[trajectory]'")
    unknown = sorted(set(tr) - _TRAJ)
    if unknown:
        raise ConfigError(f"{path}: unknown key 'trajectory.{unknown[0]}'")
    try:
        wp = np.asarray(tr["waypoints_deg"], float)
    except KeyError:
        raise ConfigError(f"{path}: missing key 'trajectory.waypoints_deg'") from None
    except (TypeError, ValueError):
        raise ConfigError(f"{path}: 'trajectory.waypoints_deg' must be rows of numbers") from None
    if wp.ndim != 2 or wp.shape[1] != 4 or len(wp) < 2:
        raise ConfigError(f"{path}: 'trajectory.waypoints_deg' must be >= 2 rows of 4 angles, got shape {wp.shape}")
    K = len(wp)
    move = _per_waypoint(tr, "move_time", K, path)
    dwell = _per_waypoint(tr, "dwell", K, path)
    if np.any(move <= 0):
        raise ConfigError(f"{path}: 'trajectory.move_time' must be positive")
    if np.any(dwell < 0):
        raise ConfigError(f"{path}: 'trajectory.dwell' must be >= 0")
    cyclic = tr.get("cyclic", True)
    if not isinstance(cyclic, bool):
        raise ConfigError(f"{path}: 'trajectory.cyclic' must be true or false")
    traj = P2P(np.deg2rad(wp), move, dwell, cyclic)
    load = parse_schedule(data.get("load_schedule", [[0.0, 0.0]]), f"{path}: 'load_schedule'")
    return Scenario(
        name=name, description=str(desc), duration=duration, trajectory=traj, load=load,
        payload_radius=_number(data, "payload_radius", "", path, 0.0, 0.0),
        dropout_rate=_number(data, "dropout_rate", "", path, 0.0, 0.0),
        time_jitter=_number(data, "time_jitter", "", path, 0.0, 0.0),
        source=str(path),
    )


def parse_schedule(value, what: str = "--load-schedule") -> LoadSchedule:
    """A load schedule from ``"T:KG,T:KG"`` or a list of ``[t, kg]`` pairs.

    Raises ConfigError naming ``what`` on a bad entry, negative mass or unsorted times.
    """
    pairs = []
    if isinstance(value, str):
        for item in value.split(","):
            item = item.strip()
            if not item:
                continue
            try:
                t, m = item.split(":")
                pairs.append((float(t), float(m)))
            except ValueError:
                raise ConfigError(f"{what}: '{item}' is not T:KG (seconds:kilograms)") from None
    else:
        try:
            for p in value:
                t, m = p
                if isinstance(t, bool) or isinstance(m, bool):
                    raise TypeError
                pairs.append((float(t), float(m)))
        except (TypeError, ValueError):
            raise ConfigError(f"{what}: must be a list of [t, kg] pairs") from None
    if not pairs:
        raise ConfigError(f"{what}: no entries")
    arr = np.asarray(pairs)
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{what}: entries must be finite")
    if np.any(arr[:, 1] < 0):
        raise ConfigError(f"{what}: a payload mass is negative")
    if np.any(np.diff(arr[:, 0]) <= 0):
        raise ConfigError(f"{what}: times must increase")
    return LoadSchedule.from_pairs(arr)


def load_scenario(path_or_name) -> Scenario:
    """Read a scenario file, or one of recipes/scenarios by name (``paper_p2p``, ...)."""
    data, p = read_toml(path_or_name, "scenarios", "scenario",
                        f" (known: {', '.join(SCENARIO_NAMES)})")
    return scenario_from_dict(data, str(p))


# ---------------------------------------------------------------- checks against a rig


@dataclass(frozen=True)
class TrajectoryCheck:
    """How a scenario's reference sits in a rig: joint-limit and stroke margins, pump demand.

    joint_margin : ndarray (4,), rad;  stroke_margin : ndarray (4,), m (both: closest approach)
    peak_demand : m^3/s (supply flow the reference needs, :func:`supply_demand`);
    demand_ratio : peak_demand / pump_flow
    """

    joint_margin: np.ndarray
    stroke_margin: np.ndarray
    peak_demand: float
    demand_ratio: float


def check_trajectory(scenario: Scenario, rig, dt: float = 0.005) -> TrajectoryCheck:
    """Measure the reference against the rig's joint limits, strokes and pump flow."""
    t = np.arange(0.0, scenario.duration + dt / 2, dt)
    q, qd, _ = scenario.trajectory.evaluate(t)
    lo = np.array([j.q_min for j in rig.joints])
    hi = np.array([j.q_max for j in rig.joints])
    jm = np.minimum(q.min(0) - lo, hi - q.max(0))
    x = rig.actuators.piston_position(q)
    sm = np.minimum(x.min(0), rig.actuators.stroke - x.max(0))
    peak = float(supply_demand(rig, q, qd).max())
    return TrajectoryCheck(jm, sm, peak, peak / rig.hydraulics.pump_flow)


def validate_scenario(scenario: Scenario, rig) -> TrajectoryCheck:
    """Raise ConfigError if the reference leaves a joint's range or a cylinder's stroke."""
    chk = check_trajectory(scenario, rig)
    for i, j in enumerate(rig.joints):
        if chk.joint_margin[i] < 0:
            raise ConfigError(f"{scenario.source or scenario.name}: the trajectory leaves joint {j.name}'s "
                              f"range [{j.q_min}, {j.q_max}] rad by {-chk.joint_margin[i]:.3f} rad")
        if chk.stroke_margin[i] < 0:
            raise ConfigError(f"{scenario.source or scenario.name}: the trajectory leaves actuator {j.name}'s "
                              f"stroke by {-chk.stroke_margin[i] * 1000:.1f} mm")
    return chk
