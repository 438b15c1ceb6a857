"""C1 / C2 / C3 with derived gains on drawn rigs (benchmarks/rig_draw.py): issue-style acceptance per rig.

    python benchmarks/heldout_rigs.py OUT_DIR --seeds 1-8 [--duration 60] [--joint1-duration 26.4]
        [--calibration-duration S] [--rig-seed N] [--sample-time S] [--verify] [-j 2]

Draws one rig file per seed into OUT_DIR/rigs, writes a ``controllers_rigs`` study recipe over them
(paper_sim with 5 and 10 kg, slew_heavy for joint 1, each rig file calibrated from an empty-arm C1
run, gains derived from each rig file: docs/tuning.md) and runs it (hydrolog.studies.run_study), then
prints per rig and payload: the max error of C1 / C2 / C3 per joint (deg), C2's reduction against
C3 (%), the worst valve saturation (%) and each check (C2 <= 0.2 deg, C2 < C1, C2 cuts C3 >= 25 %
on joints 2-4, saturation <= 5 %), and the joint-1 scenario's C2 against C3.  The study's own
report (controllers_rigs.md / .json) is in OUT_DIR/study.  ``--rig-seed N`` runs the machine drawn
from each rig file by rig seed N (its valves' flow spread, masses, friction, overlap; default: the
lab's rig seed, whose valve spread gives joint 4 the largest flow deficit on every rig).  ``--sample-time S``
samples every drawn arm's controller at S seconds instead of its drawn period.  ``--verify``
gives each rig the set ``hydrolog tune --verify`` writes for its calibrated file (the rule's raised
d2_hat zero on a slew checked on that file's own simulated machines, hydrolog.sim.verify).  Slow: 9 runs per rig (about 3 min of
CPU per rig with 60 s runs at 10 ms sampling on the machine named in README).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from rig_draw import parse_seeds, write_rigs  # noqa: E402


def summary(data: dict) -> str:
    lines = []
    for name, e in data["rigs"].items():
        for m, v in e["masses"].items():
            t, a = v["table2"], v["acceptance"]
            f = lambda k: "/".join(f"{x:.3f}" for x in t[k]["max_error_deg"])  # noqa: E731
            sat = max(a["worst_saturation"].values())
            lines.append(f"{name} {float(m):g} kg  C1 {f('C1')}  C2 {f('C2')}  C3 {f('C3')}  "
                         f"C2 vs C3 {'/'.join(f'{x:.0f}' for x in a['reduction_vs_c3_pct'])} %  sat {100 * sat:.1f} %  "
                         f"<=0.2 {'y' if a['c2_le_0.2deg'] else 'N'} <C1 {'y' if a['c2_lt_c1'] else 'N'} "
                         f"25% {'y' if a['c2_cuts_c3_25pct_j2_4'] else 'N'} sat {'y' if a['saturation_le_5pct'] else 'N'}"
                         + ("  C3 carries the payload in d1_hat on j" + ",".join(
                             str(j + 1) for j in range(1, 4) if v.get("c3_carries_payload", [False] * 4)[j])
                            if any(v.get("c3_carries_payload", [False] * 4)[1:]) else ""))
        if "gain_check" in e and e["gain_check"]["joints"]:
            c = e["gain_check"]
            lines.append(f"{name} tune --verify: zero {'raised' if c['raise_free_zero'] else 'kept slow'} "
                         f"(worst j1 {c['raised_deg'][0]:.3f} raised, {c['slow_deg'][0]:.3f} slow)")
        if "joint1" in e:
            j = e["joint1"]["max_error_deg"]
            lines.append(f"{name} slew_heavy j1: C1 {j['C1'][0]:.3f} C2 {j['C2'][0]:.3f} C3 {j['C3'][0]:.3f}  "
                         f"C2 vs C3 {e['joint1']['c2_vs_c3_joint1_pct']:.1f} %")
    ok = sum(e["all"] for e in data["rigs"].values())
    lines.append(f"all checks met on {ok} of {len(data['rigs'])} rigs")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--seeds", default="1-8")
    ap.add_argument("--prefix", default="gen")
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--joint1-duration", type=float, default=26.4)
    ap.add_argument("--masses", default="5,10")
    ap.add_argument("--calibration-duration", type=float, default=None,
                    help="s of the empty-arm C1 run each rig file is calibrated on (default: paper_p2p's 120 s)")
    ap.add_argument("--rig-seed", type=int, default=None, help="physical machine drawn from each file (default: the lab's)")
    ap.add_argument("--sample-time", type=float, default=None,
                    help="s: the drawn arms with their controller sampled at this period (outside the draw's 5-30 ms)")
    ap.add_argument("--no-joint1", action="store_true")
    ap.add_argument("--verify", action="store_true",
                    help="each rig's set as `hydrolog tune --verify` writes it (the study's verify_gains)")
    ap.add_argument("-j", "--jobs", type=int, default=2)
    a = ap.parse_args(argv)
    from hydrolog.studies import run_study

    paths = write_rigs(a.out / "rigs", parse_seeds(a.seeds), a.prefix, a.sample_time)
    rec = a.out / "study.toml"
    lines = ['kind = "controllers_rigs"', "rigs = [" + ", ".join(json.dumps(str(p)) for p in paths) + "]",
             'scenario = "paper_sim"', f"load_masses = [{a.masses}]", "seeds = [0]", f"duration = {a.duration}",
             "calibrate = true"]
    if a.calibration_duration:
        lines.append(f"calibration_duration = {a.calibration_duration}")
    if a.rig_seed is not None:
        lines.append(f"rig_seed = {a.rig_seed}")
    if a.verify:
        lines.append("verify_gains = true")
    if not a.no_joint1:
        lines += ['joint1_scenario = "slew_heavy"', f"joint1_duration = {a.joint1_duration}"]
    rec.write_text("\n".join(lines) + "\n")
    t0, c0 = time.time(), os.times()
    data = run_study(rec, a.out / "study", jobs=a.jobs)
    c1 = os.times()
    cpu = (c1.user + c1.system + c1.children_user + c1.children_system
           - c0.user - c0.system - c0.children_user - c0.children_system)
    text = summary(data)
    print(text)
    print(f"{time.time() - t0:.0f} s wall, {cpu:.0f} s CPU, load average {os.getloadavg()[0]:.1f}")
    (a.out / "summary.txt").write_text(text + "\n")


if __name__ == "__main__":
    main()
