"""Which term carries a drawn rig's C2 error: each of the machine's departures from its file taken out in turn.

    python benchmarks/joint_terms.py fy505 --rig-seed 2 [--joint 1] [--duration 30] [--mass 5] [--spool-lag 1.4]
        [--calibrated] [--quiet-sensors]

The rig is drawn by benchmarks/rig_draw.py from its name (prefix and seed: ``fy505`` is seed 505 with
prefix ``fy``) or read from a rig file or recipe name.  C2 runs ``paper_sim`` on the uncalibrated file
with its derived gains (docs/tuning.md), once as drawn, then with one departure of the machine from the
file removed at a time: exact valves (``tolerances.valve_flow`` 0: the plant's flow gains are the file's),
the valve overlap's inverse at the plant's own overlap (what the controller cannot know: the file gives
the band), no Stribeck breakaway (``plant.stribeck_ratio`` 1), every other tolerance 0, and the three
first together, and with ``--spool-lag F`` (repeatable) the machine's spools F times slower than the file
states (the controller reads the file).  It prints the joint's max error (deg) for each, then, for the run as drawn, the
largest error events with the law's quantities there (Z2, Z3 of eq. 11, 16; d1_hat, d2_hat of eq. 25
against their bounds d1_max, d2_max): docs/drawn-rigs.md, "d2_hat's integral on a soft slew".

Each case prints the measured angle's max error (what the studies report) and the arm's own (the
simulated plant's true angle, which no rig log has).  ``--calibrated`` runs each case as the studies do:
its machine's empty-arm C1 run calibrated first (``hydrolog calibrate``: masses, friction, the valves'
gains and overlap) and C2's model built on that file; ``--quiet-sensors`` makes the angle sensors exact
in every case, so that the measured error is the arm's (docs/tuning.md, "The study over machines":
reach4dof's joint 4, ``reach4dof --joint 4 --mass 5 --duration 60 --calibrated --quiet-sensors``).
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from rig_draw import draw_rig  # noqa: E402


def _rig(spec: str):
    m = re.fullmatch(r"([a-z]+)(\d+)", spec)
    if m and not Path(spec).exists():
        return draw_rig(int(m.group(2)), m.group(1))
    from hydrolog.api import load_rig

    return load_rig(spec)


def _run(rig, rig_seed, mass, duration, options, record=False):
    """C2 on ``paper_sim``: (log, the law's diagnostics per sample if ``record``, the arm's true angles
    (N, 4) rad, read from the plant before each measurement)."""
    import hydrolog.sim as hs
    from hydrolog.sim.plant import Plant

    rec = []
    truth = []
    make = hs.make_controller
    measure = Plant.measure

    def measured(plant, *args, **kw):
        truth.append(np.array(plant.state.q, float))
        return measure(plant, *args, **kw)

    def recording(name, r, **o):
        c = make(name, r, **o)
        step = c.step

        def stepped(sample):
            u = step(sample)
            rec.append({k: np.array(v, float) for k, v in c.diagnostics().items()})
            return u

        c.step = stepped
        return c

    if record:
        hs.make_controller = recording
    Plant.measure = measured
    try:
        log = hs.simulate("paper_sim", rig=rig, controller="diarc", load_mass=mass, duration=duration,
                          rig_seed=rig_seed, controller_options=options)
    finally:
        hs.make_controller = make
        Plant.measure = measure
    return log, rec, np.array(truth)


def _calibrated(rig, rig_seed, tmp: Path, name: str) -> dict:
    """The options that give C2 the file ``hydrolog calibrate`` writes for this case's machine."""
    from hydrolog.rig import rig_to_toml
    from hydrolog.studies.controllers import calibrate_rig

    d = tmp / name.replace(" ", "_").replace("'", "")
    d.mkdir(parents=True, exist_ok=True)
    path = d / "rig.toml"
    path.write_text(rig_to_toml(rig))
    return {"gains": "derived", "model_rig": calibrate_rig({"rig": str(path), "rig_seed": rig_seed}, d)["path"]}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rig")
    ap.add_argument("--rig-seed", type=int, default=None)
    ap.add_argument("--joint", type=int, default=1)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--mass", type=float, default=5.0)
    ap.add_argument("--spool-lag", type=float, action="append", default=[],
                    help="also run the machine with its spools this many times slower than the file states")
    ap.add_argument("--calibrated", action="store_true",
                    help="give C2 the calibrated file of each case's machine, as the studies do")
    ap.add_argument("--quiet-sensors", action="store_true", help="exact angle sensors in every case")
    a = ap.parse_args(argv)
    from hydrolog.control.tuning import derive_diarc
    from hydrolog.sim.perturb import LAB_RIG_SEED

    rig = _rig(a.rig)
    if a.quiet_sensors:
        rig = rig.replace(sensors=dataclasses.replace(rig.sensors, angle_noise=0.0, angle_bits=32))
    j = a.joint - 1
    seed = LAB_RIG_SEED if a.rig_seed is None else a.rig_seed
    tol, plant = rig.tolerances, rig.plant
    exact = {"valve_flow": 0.0}
    zero = {k: 0.0 for k in ("link_mass", "link_inertia", "friction", "bulk_modulus")}
    cases = [
        ("as drawn", rig, {}),
        ("exact valves", rig.replace(tolerances=dataclasses.replace(tol, **exact)), {}),
        ("inverse at the plant's overlap", rig, {"deadband_comp": plant.valve_deadband}),
        ("no Stribeck breakaway", rig.replace(plant=dataclasses.replace(plant, stribeck_ratio=1.0)), {}),
        ("masses, friction, oil exact", rig.replace(tolerances=dataclasses.replace(tol, **zero)), {}),
        ("the first three together",
         rig.replace(tolerances=dataclasses.replace(tol, **exact), plant=dataclasses.replace(plant, stribeck_ratio=1.0)),
         {"deadband_comp": plant.valve_deadband}),
    ]
    # the other way: a departure the file does not allow for, the machine's spool lag off the stated
    # valve.time_constant (the controller, its gains and its valve-lag compensation read the file)
    # (pinned at f x the file's on every valve: [plant] spool_lag_scale, so no drawn spread on top)
    for f in a.spool_lag:
        slow = rig.replace(plant=dataclasses.replace(plant, spool_lag_scale=f))
        cases.append((f"spool lag {f:g} x the file's", slow, {"model_rig": rig}))
    tmp = Path(tempfile.mkdtemp(prefix="joint_terms_"))
    first = {}
    for name, r, opts in cases:
        if a.calibrated:
            opts = {**_calibrated(r, seed, tmp, name), **{k: v for k, v in opts.items() if k != "model_rig"}}
        first = first or opts
        log, _, truth = _run(r, seed, a.mass, a.duration, opts)
        ref = log.block("qref")[:, j]
        e = np.degrees(np.abs(log.block("q")[:, j] - ref)).max()
        arm = np.degrees(np.abs(truth[:, j] - ref[: len(truth)])).max()
        print(f"{name:32s} joint {a.joint} max error {e:.3f} deg (the arm's own {arm:.3f})", flush=True)
    g = derive_diarc(rig)
    log, rec, _ = _run(rig, seed, a.mass, a.duration, first, record=True)
    t = log.frame["t"].to_numpy()
    e = np.degrees(log.block("q")[:, j] - log.block("qref")[:, j])
    val = lambda key: np.array([r[key][j] if key in r else np.nan for r in rec])  # noqa: E731
    Z2, Z3, d1, d2, qd_d = (val(k) for k in ("Z2", "Z3", "d1_hat", "d2_hat", "qd_d"))
    print(f"d1_max {g.d1_max[j]:.3g} N m, d2_max {g.d2_max[j]:.3g} m^2/s; d1_hat at its bound "
          f"{100 * np.nanmean(np.abs(d1) >= 0.999 * g.d1_max[j]):.0f} % of the time, d2_hat "
          f"{100 * np.nanmean(np.abs(d2) >= 0.999 * g.d2_max[j]):.0f} %")
    gap = max(1, int(round(0.5 / rig.sample_time)))
    order = np.argsort(-np.abs(e))
    shown = []
    for k in order:
        if len(shown) == 5:
            break
        if all(abs(k - s) > gap for s in shown):
            shown.append(k)
            print(f"  t {t[k]:7.2f} s  error {e[k]:+.3f} deg  qd_d {qd_d[k]:+.3f} rad/s  Z2 {Z2[k]:+.4f} rad/s  "
                  f"Z3 {Z3[k]:+8.1f} N  d1_hat {d1[k]:+7.2f} N m  d2_hat {d2[k]:+.2e} m^2/s")


if __name__ == "__main__":
    main()
