"""The least-damped modes of C2's closed loop per joint, linearized from the code that runs it.

    python benchmarks/loop_modes.py fz602 [--points 3] [--slow-zero]

The rig is drawn by benchmarks/rig_draw.py from its name (``fz602``: seed 602, prefix ``fz``) or read
from a rig file or recipe name.  At each pose of a grid over the joint-range box (``--points`` per
joint, within 90 % of each range) and at the payloads 0 and ``payload_max``, the one-sample map of the
closed loop is differentiated numerically (central differences):

- the plant is the simulator's (:class:`hydrolog.sim.plant.Plant`, the rig file's nominal machine, its
  ``ideal`` form: no valve deadband, no Stribeck breakaway) with the Coulomb friction taken out, so
  that the map is smooth;
- the controller is C2 as the simulator builds it with the gains derived from the rig file (the
  derivation sees the friction), its estimator held at the file's parameters with the payload known,
  no deadband inverse;
- the reference is a slow ramp (0.02 rad/s on every joint) reached after 2 s, so that every valve's
  flow keeps one sign (the orifice law of eq. 5 and its inverse switch formula at zero flow: at rest a
  central difference across the switch mixes the two sides);
- the state is the plant's (q, qd, pa, pb, spool, ps), the velocity tracker's (x, v, a), eq. 25's
  d1_hat, d2_hat and the valve-lag compensation's predicted spool (hydrolog.control.valve_lag; held at 0
  with a set that has none): 45 numbers.

Each eigenvalue z of the map gives a mode s = ln(z) / Ts, its frequency |s| (rad/s) and damping
-Re(s) / |s|; a mode belongs to the joint whose states carry most of its eigenvector.  Printed per
joint: the least-damped oscillatory mode over the grid, in all and above omega_3 / 2 (the force
loop's band, omega_3 = min(1/Ts, omega_v), docs/tuning.md), with its pose and payload.  ``--slow-zero``
also runs the set with d2_hat's integral zero kept at the gravity-loaded joints' min(omega_3 / 10,
omega_1 / 2) where the rule raises it (a slew in N_GAMMA2_FREE's class; derive_diarc's
``raise_free_zero=False``, what ``hydrolog tune --verify`` writes when it keeps the slow zero).

What it is for: docs/drawn-rigs.md, "fz602's limit cycle, linearized".  What it is not: a check of
the loop as it runs.  Friction, the deadband and its inverse, the projections of eq. 25 and the
estimator are left out, so a mode it finds lightly damped may be damped by them in the simulator,
and the other way round (on several drawn rigs that meet every check it shows low-frequency modes of
negative damping that no simulation shows).
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from joint_terms import _rig  # noqa: E402

#: rad/s, the reference ramp the loop is linearized on
RAMP = 0.02
#: s of closed loop before the map is differentiated
SETTLE = 2.0
#: central-difference steps per state: q, qd, pa, pb, spool, ps; tracker x, v, a; d1_hat, d2_hat;
#: the compensation's predicted spool
_STEPS = np.concatenate([np.full(4, 1e-6), np.full(4, 1e-5), np.full(8, 10.0), np.full(4, 1e-6), [10.0],
                         np.full(4, 1e-6), np.full(4, 1e-5), np.full(4, 1e-4), np.full(4, 1e-3), np.full(4, 1e-10),
                         np.full(4, 1e-6)])
#: the joint each state belongs to (-1: the supply pressure)
_JOINT = np.concatenate([np.arange(4)] * 5 + [[-1]] + [np.arange(4)] * 6)


class _Ramp:
    """The reference's rate, acceleration and jerk for the controller: a ramp of RAMP rad/s."""

    def update(self, t, qref):
        return np.array([np.full(4, RAMP), np.zeros(4), np.zeros(4)])


def without_coulomb(rig):
    """The rig with every joint's Coulomb friction at 0 (the plant's and the model's)."""
    return rig.replace(joints=tuple(dataclasses.replace(j, friction=dataclasses.replace(j.friction, coulomb=0.0))
                                    for j in rig.joints))


def loop(rig, config, q, mass):
    """Plant and C2 on a ramp that reaches pose ``q`` after SETTLE s; returns (plant, ctrl, qref)."""
    from hydrolog.control.diarc import DiarcController
    from hydrolog.sim.plant import Plant

    smooth = without_coulomb(rig)
    q0 = q - RAMP * SETTLE
    plant = Plant(smooth, load_mass=mass, ideal=True, q0=q0)
    ctrl = DiarcController(smooth, dataclasses.replace(config, use_estimator=False, deadband_comp=0.0,
                                                       start_seed=False))
    ctrl.estimator.theta_hat[0] = mass  # C2 with the payload known
    ctrl.refdiff = _Ramp()
    n = int(round(SETTLE / rig.sample_time))
    for k in range(n):
        sample_step(plant, ctrl, q0 + RAMP * k * rig.sample_time, rig.sample_time)
    return plant, ctrl, q0 + RAMP * n * rig.sample_time


def sample_step(plant, ctrl, qref, Ts):
    """One sample of the closed loop: measure, control, hold the command for Ts."""
    from hydrolog.step import Sample

    m = plant.measure()
    u = ctrl.step(Sample(t=m.t, q=m.q, pa=m.pa, pb=m.pb, qref=qref, ps=m.ps))
    plant.step(u, Ts)


def state(plant, ctrl) -> np.ndarray:
    s = plant.state
    x, v, a = ctrl.tracker.state
    lag = np.zeros(4) if ctrl.valve_lag is None else ctrl.valve_lag.x
    return np.concatenate([s.q, s.qd, s.pa, s.pb, s.spool, [s.ps], x, v, a, ctrl.d1_hat, ctrl.d2_hat, lag])


def set_state(plant, ctrl, x, t, t_last) -> None:
    from hydrolog.sim.plant import PlantState

    plant.state = PlantState(t=t, q=x[0:4].copy(), qd=x[4:8].copy(), pa=x[8:12].copy(), pb=x[12:16].copy(),
                             spool=x[16:20].copy(), ps=float(x[20]))
    ctrl.tracker.state = (x[21:25].copy(), x[25:29].copy(), x[29:33].copy())
    ctrl.d1_hat[:] = x[33:37]
    ctrl.d2_hat[:] = x[37:41]
    if ctrl.valve_lag is not None:
        ctrl.valve_lag.x = x[41:45].copy()
    ctrl.t_last = t_last


def jacobian(plant, ctrl, qref, Ts) -> np.ndarray:
    """d x_(k+1) / d x_k of the one-sample map, scaled by the steps (so that the states compare)."""
    x0, t0, tl = state(plant, ctrl), plant.state.t, ctrl.t_last
    n = len(x0)
    J = np.empty((n, n))
    for i in range(n):
        out = []
        for sign in (1.0, -1.0):
            x = x0.copy()
            x[i] += sign * _STEPS[i]
            set_state(plant, ctrl, x, t0, tl)
            sample_step(plant, ctrl, qref, Ts)
            out.append(state(plant, ctrl))
        J[:, i] = (out[0] - out[1]) / (2 * _STEPS[i])
    set_state(plant, ctrl, x0, t0, tl)
    return J * _STEPS[None, :] / _STEPS[:, None]


def modes(J, Ts):
    """Per eigenvalue: frequency (rad/s), damping, the joint it belongs to, and whether it oscillates."""
    lam, V = np.linalg.eig(J)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.log(lam.astype(complex)) / Ts
        wn = np.abs(s)
        zeta = -s.real / np.where(wn > 0, wn, 1.0)
    share = np.array([[np.linalg.norm(V[_JOINT == j, k]) for j in range(4)] for k in range(len(lam))])
    return wn, zeta, share.argmax(1), (wn > 1.0) & (np.abs(s.imag) > 1e-6)


def scan(rig, config, points=3):
    """The least-damped oscillatory mode per joint over the grid: {joint: [(zeta, wn, q, m, band)]}."""
    from hydrolog.control.tuning import scan_joints

    w3 = np.minimum(1.0 / rig.sample_time, scan_joints(rig, grid=3).omega_v)
    axes = [np.linspace(0.9 * j.q_min, 0.9 * j.q_max, points) for j in rig.joints]
    rows = []
    for m in (0.0, rig.payload_max):
        for q in itertools.product(*axes):
            plant, ctrl, qref = loop(rig, config, np.array(q), m)
            wn, zeta, joint, osc = modes(jacobian(plant, ctrl, qref, rig.sample_time), rig.sample_time)
            for k in np.flatnonzero(osc):
                rows.append((zeta[k], wn[k], joint[k], np.array(q), m, wn[k] > w3[joint[k]] / 2))
    return rows


def worst(rows, joint, band=False):
    mine = [r for r in rows if r[2] == joint and (r[5] or not band)]
    return min(mine, key=lambda r: r[0]) if mine else None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rig")
    ap.add_argument("--points", type=int, default=3)
    ap.add_argument("--slow-zero", action="store_true")
    a = ap.parse_args(argv)
    from hydrolog.control.diarc import load_diarc_config

    rig = _rig(a.rig)
    base = load_diarc_config()
    cases = [("rule", base.with_derived(rig))]
    if a.slow_zero:  # the set hydrolog tune --verify writes when it keeps the slow zero
        cases.append(("the slew's zero slow", base.with_derived(rig, raise_free_zero=False)))
    for label, c in cases:
        rows = scan(rig, c, a.points)
        print(f"{rig.name}, {label}:")
        for j in range(4):
            for band in (False, True):
                r = worst(rows, j, band)
                where = "above omega_3/2" if band else "any frequency  "
                print(f"  joint {j + 1} {where}: " + ("none" if r is None else
                      f"damping {r[0]:+.3f} at {r[1]:6.1f} rad/s, q {np.degrees(r[3]).round(0)} deg, {r[4]:g} kg"))


if __name__ == "__main__":
    main()
