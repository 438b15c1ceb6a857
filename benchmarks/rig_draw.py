"""Draw differently built 4-DOF hydraulic arms as rig files, for checking gains on rigs nobody tuned for.

    python benchmarks/rig_draw.py OUT_DIR --seeds 1-8 [--prefix gen]

Each seed gives one arm in hydrolog's rig schema (hydrolog.rig), drawn as a designer would build
one, within physically sensible ranges and unlike the four shipped rigs in its mix:

- the controller's sample time (5-30 ms), oil bulk modulus (0.8-1.8 GPa), supply (8-21 MPa);
- link lengths and masses (a linear density per link, steel or aluminium box sections);
- the slew joint driven by a rack-and-pinion rotary actuator or by a linear cylinder on a crank;
- bores and rod ratios from the catalogue series (25-80 mm, rod/bore 0.5-0.7), triangle mounts
  whose moment arm stays positive over the range, strokes that fit the range with 10 mm at each end;
- valves sized for a design speed of the joint (next catalogue size up, 3-60 L/min at 7 MPa),
  spool lags of 5-25 ms; pump flow a share of the valves' sum; hose volumes from a hose length;
- seal friction from a seal force per mm of bore (3-7 N/mm) times the mid-range moment arm; the
  plant's Stribeck ratio and valve deadband (the valves' stated overlap, ``hydraulics.valve_deadband``,
  drawn so that the plant's lies within ``tolerances.valve_deadband`` of it); hoses of 0.3-2 m to each port.

The joint ranges contain recipes/scenarios/paper_sim.toml's and slew_heavy.toml's waypoints.  Nothing
here reads the shipped rigs or the derivation rule: the draws are for judging the rule
(benchmarks/heldout_rigs.py), not for fitting it.  ``draw_rig(seed)`` returns a validated
:class:`hydrolog.rig.Rig`; ``write_rigs`` writes them with ``hydrolog.rig.rig_to_toml``.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path

import numpy as np

from hydrolog.rig import (Actuator, Friction, Hydraulics, Joint, Link, Plant, Rig, Sensors, Tolerances, Valve,
                          load_rig, rig_to_toml)

#: catalogue cylinder bores, m
BORES = (0.025, 0.032, 0.04, 0.05, 0.063, 0.08)
#: catalogue valve sizes, L/min at 7 MPa (two lands)
VALVE_LPM = (3.0, 5.0, 6.0, 10.0, 12.0, 16.0, 20.0, 24.0, 30.0, 40.0, 60.0)
#: joint ranges, rad (they hold paper_sim's and slew_heavy's waypoints: j1 +-25 deg, j2 10-45 deg,
#: j3 -90..-25 deg, j4 -15..30 deg)
RANGES = {2: (-0.3, 1.2), 3: (-1.8, 0.0), 4: (-1.0, 1.0)}


def _u(rng, lo, hi):
    return float(rng.uniform(lo, hi))


def _valve(rng, flow_m3s: float, tau_lo: float, tau_hi: float) -> Valve:
    """The next catalogue valve above ``flow_m3s`` at a 7 MPa rating."""
    lpm = flow_m3s * 6e4
    size = next((s for s in VALVE_LPM if s >= lpm), VALVE_LPM[-1])
    return Valve(rated_flow=size / 6e4, rated_dp=7.0e6, u_max=10.0, time_constant=_u(rng, tau_lo, tau_hi))


def _mount(q_lo, q_hi, phi0, a, b):
    """Stroke and retracted length of a cylinder on a triangle mount over [q_lo, q_hi], 10 mm each end."""
    q = np.linspace(q_lo, q_hi, 401)
    lq = np.sqrt(a * a + b * b - 2 * a * b * np.cos(q + phi0))
    mu = a * b * np.sin(q + phi0) / lq
    return float(lq.min() - 0.01), float(lq.max() - lq.min() + 0.02), float(mu.min()), float(mu.max())


def _area(bore, rod):
    return math.pi / 4 * bore**2, math.pi / 4 * (bore**2 - rod**2)


def draw_rig(seed: int, prefix: str = "gen") -> Rig:
    """One arm, drawn from ``seed`` (numpy's default_rng); a validated Rig named ``{prefix}{seed:03d}``."""
    rng = np.random.default_rng(seed)
    ts = float(rng.choice([0.005, 0.01, 0.015, 0.02, 0.025, 0.03]))
    ps = _u(rng, 8e6, 21e6)
    pt = _u(rng, 0.1e6, 0.5e6)
    beta = _u(rng, 0.8e9, 1.8e9)
    hose_id = float(rng.choice([0.006, 0.008, 0.010]))
    steel = rng.random() < 0.5
    scale = _u(rng, 0.8, 1.6)  # overall size of the arm against a ~1.3 m lab arm
    lengths = {1: _u(rng, 0.06, 0.2) * scale, 2: _u(rng, 0.4, 0.6) * scale, 3: _u(rng, 0.35, 0.55) * scale,
               4: _u(rng, 0.12, 0.28) * scale}
    density = {1: _u(rng, 30, 70), 2: _u(rng, 7, 14), 3: _u(rng, 6, 11), 4: _u(rng, 5, 10)}  # kg/m
    if not steel:
        density = {k: 0.6 * v for k, v in density.items()}
    load_distance = _u(rng, 0.25, 0.5)
    payload_max = float(rng.choice([12.0, 15.0, 20.0, 25.0]))
    joints = []
    flows = []
    for i in (1, 2, 3, 4):
        L = lengths[i]
        link = {"length": L, "mass": density[i] * L, "radius": _u(rng, 0.015, 0.035) * scale if i > 1 else 0.06 * scale}
        hose = _u(rng, 0.3, 2.0)  # m of hose from the valve to each port (manifold on the arm .. valves on the base)
        dead = math.pi / 4 * hose_id**2 * hose + 5e-6
        if i == 1 and rng.random() < 0.5:  # rack-and-pinion rotary actuator
            q_hi = _u(rng, 1.0, 1.6)
            q_lo = -q_hi
            bore = float(rng.choice(BORES[1:5]))
            lever = _u(rng, 0.02, 0.05)
            stroke = 2 * lever * q_hi + 0.02
            act = {"kind": "rotary", "bore": bore, "rod": 0.0, "stroke": stroke, "l_retracted": 0.2,
                   "lever": lever, "dead_volume_a": dead, "dead_volume_b": dead}
            mu_lo = mu_hi = lever
            A_a = A_b = _area(bore, 0.0)[0]
            speed = _u(rng, 1.2, 2.0)  # rad/s design slew speed
        else:
            if i == 1:  # a linear cylinder on a crank about the slew axis
                q_hi = _u(rng, 0.7, 1.0)
                q_lo = -q_hi
                b = _u(rng, 0.08, 0.16) * scale
                a = b * _u(rng, 2.0, 3.0)
                phi0 = math.pi / 2 + _u(rng, -0.15, 0.15)
                speed = _u(rng, 1.2, 2.0)
            else:
                q_lo, q_hi = RANGES[i]
                b = _u(rng, 0.08, 0.2) * scale if i < 4 else _u(rng, 0.05, 0.1) * scale
                a = b * _u(rng, 2.5, 3.5)
                phi0 = {2: _u(rng, 0.75, 1.05), 3: _u(rng, 2.15, 2.45), 4: _u(rng, 1.45, 1.7)}[i]
                speed = _u(rng, 0.6, 1.2)
            l_ret, stroke, mu_lo, mu_hi = _mount(q_lo, q_hi, phi0, a, b)
            # the bore that holds the joint's static torque (links + payload_max) at 30-60 % of the supply
            # (the rest is the valve's drop and the margin for acceleration)
            # pitch joints: the gravity torque of what lies outboard, stretched out; the slew: the
            # torque that accelerates payload_max and the links at full reach by 3 rad/s^2
            reach = sum(lengths[k] for k in range(max(i, 2), 5)) + load_distance
            mass_out = sum(density[k] * lengths[k] for k in range(max(i, 2), 5)) + payload_max
            torque = 9.81 * mass_out * reach * 0.7 if i > 1 else 3.0 * mass_out * reach**2
            need = torque / (_u(rng, 0.3, 0.6) * ps * mu_lo)
            bore = next((d for d in BORES if math.pi / 4 * d**2 >= need), BORES[-1])
            rod = bore * _u(rng, 0.5, 0.7)
            act = {"kind": "cylinder", "bore": bore, "rod": rod, "stroke": stroke, "l_retracted": l_ret,
                   "a": a, "b": b, "phi0": phi0, "dead_volume_a": dead, "dead_volume_b": dead * _u(rng, 0.9, 1.2)}
            A_a, A_b = _area(bore, rod)
        act["leakage"] = _u(rng, 1e-13, 3e-13)
        q_flow = A_a * mu_hi * speed  # cap-side flow at the design speed, m^3/s
        valve = _valve(rng, q_flow, 0.005, 0.025)
        flows.append(valve.rated_flow)
        seal = _u(rng, 3.0, 7.0) * bore * 1e3  # N of seal friction: 3-7 N per mm of bore (rotary: the rack seals)
        mu_mid = (mu_lo + mu_hi) / 2
        fric = {"coulomb": seal * mu_mid, "viscous": seal * mu_mid * _u(rng, 0.5, 1.2), "offset": 0.0}
        joints.append(Joint(name=f"j{i}", q_min=q_lo, q_max=q_hi, link=Link(**link), actuator=Actuator(**act),
                            valve=valve, friction=Friction(**fric)))
    pump = max(1.3 * max(flows), _u(rng, 0.35, 0.6) * sum(flows))
    rig = Rig(name=f"{prefix}{seed:03d}", sample_time=ts, gravity=9.81, base_height=_u(rng, 0.25, 0.7),
              load_distance=load_distance, payload_max=payload_max, joints=tuple(joints),
              hydraulics=Hydraulics(bulk_modulus=beta, supply_pressure=ps, tank_pressure=pt, pump_flow=pump,
                                    relief_gain=pump / 1e6, line_volume=_u(rng, 0.5e-3, 3e-3)),
              sensors=Sensors(angle_bits=14, angle_noise=1.5e-4, pressure_max=25e6 if ps < 18e6 else 40e6,
                              pressure_bits=16, pressure_noise=_u(rng, 2e4, 4e4)),
              plant=Plant(stribeck_ratio=_u(rng, 1.3, 1.7), stribeck_velocity=_u(rng, 0.003, 0.006),
                          stiction_velocity=0.0005, valve_deadband=_u(rng, 0.05, 0.15)),
              tolerances=Tolerances())
    # the valves' stated overlap (the datasheet figure the controller reads), drawn after every other
    # draw so that each seed's machine is the one it was before the figure was stated: the plant's
    # overlap (above) lies within tolerances.valve_deadband of it, truth = stated (1 + tol u)
    stated = rig.plant.valve_deadband / (1.0 + rig.tolerances.valve_deadband * rng.uniform(-1.0, 1.0))
    return rig.replace(hydraulics=dataclasses.replace(rig.hydraulics, valve_deadband=round(stated, 4)))


def write_rigs(out: Path, seeds, prefix: str = "gen", sample_time: float | None = None) -> list[Path]:
    """Write one rig file per seed into ``out`` and load each back (the schema's own checks).

    ``sample_time`` (s): the same arms with their controller sampled at that period instead of the
    drawn one (a QUARC target at 1 kHz is 0.001), for judging the rule outside the draw's 5-30 ms."""
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for s in seeds:
        rig = draw_rig(s, prefix)
        note = f"Drawn by benchmarks/rig_draw.py, seed {s}: not a shipped rig."
        if sample_time:
            note += f" Sampled at {sample_time:g} s instead of the drawn {rig.sample_time:g} s."
            rig = rig.replace(sample_time=float(sample_time))
        p = out / f"{rig.name}.toml"
        p.write_text(rig_to_toml(rig, note))
        load_rig(p)
        paths.append(p)
    return paths


def parse_seeds(text: str) -> list[int]:
    """``1-8`` or ``1,4,9`` or ``101-104,110``."""
    out = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out += list(range(int(lo), int(hi or lo) + 1))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--seeds", default="1-8")
    ap.add_argument("--prefix", default="gen")
    ap.add_argument("--sample-time", type=float, default=None, help="s: sample every arm at this period")
    a = ap.parse_args(argv)
    for p in write_rigs(a.out, parse_seeds(a.seeds), a.prefix, a.sample_time):
        print(p)


if __name__ == "__main__":
    main()
