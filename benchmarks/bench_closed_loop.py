"""Whole-process speed of the closed loops users wait for: each command run as its own process.

    python benchmarks/bench_closed_loop.py [--repeat N] [--only NAME] [--cold]

- ``diarc_sim``: ``hydrolog simulate paper_sim --controller diarc --duration 300`` (C2, the
  estimator in the loop; goal <= 6 s, 50x real time);
- ``pid_p2p``: ``hydrolog simulate paper_p2p --controller pid --duration 300`` (goal <= 3 s);
- ``live_emulated``: ``hydrolog live --can --emulate load_steps --duration 120`` (goal <= 4 s).

Each is timed as a whole process (imports, numba's cache load or compile, the run, the output
file), wall clock and CPU (user + sys of the child), with the machine's load average before and
after: on a shared machine the CPU figure is the one that does not move with the load.
``--cold`` first runs each case with an empty numba cache (``NUMBA_CACHE_DIR`` a fresh folder:
everything compiled, as on the first run after an install), then the warm runs, which load
the package's cache (docs/kernel.md, "Speed").
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

CASES = {
    "diarc_sim": (["simulate", "paper_sim", "--controller", "diarc", "--duration", "300", "-o", "{tmp}/s.csv"], 300, 6.0),
    "pid_p2p": (["simulate", "paper_p2p", "--controller", "pid", "--duration", "300", "-o", "{tmp}/p.csv"], 300, 3.0),
    "live_emulated": (["live", "--can", "--emulate", "load_steps", "--duration", "120"], 120, 4.0),
}


def run(args, env=None):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "hydrolog", *args], capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if res.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed:\n{res.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2, help="runs per case (the first may compile)")
    ap.add_argument("--only", choices=sorted(CASES), default=None)
    ap.add_argument("--cold", action="store_true", help="first a run with an empty numba cache (compile time)")
    args = ap.parse_args(argv)
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, (cmd, seconds, goal) in CASES.items():
            if args.only and name != args.only:
                continue
            cmd = [c.format(tmp=tmp) for c in cmd]
            runs = []
            cold = None
            if args.cold:
                with tempfile.TemporaryDirectory() as cache:
                    load0 = os.getloadavg()[0]
                    wall, cpu = run(cmd, env=dict(os.environ, NUMBA_CACHE_DIR=cache))
                cold = {"wall_s": wall, "cpu_s": cpu, "load_before": load0, "load_after": os.getloadavg()[0]}
                print(f"{name:14s} cold : {wall:6.2f} s wall, {cpu:6.2f} s CPU (empty numba cache: "
                      f"everything compiled); load {load0:.1f} -> {os.getloadavg()[0]:.1f}", flush=True)
            for k in range(args.repeat):
                load0 = os.getloadavg()[0]
                wall, cpu = run(cmd)
                runs.append({"wall_s": wall, "cpu_s": cpu, "load_before": load0, "load_after": os.getloadavg()[0]})
                print(f"{name:14s} run {k}: {wall:6.2f} s wall ({seconds / wall:5.1f}x real time), "
                      f"{cpu:6.2f} s CPU ({seconds / cpu:5.1f}x per CPU s); goal <= {goal:.0f} s; "
                      f"load {load0:.1f} -> {os.getloadavg()[0]:.1f}", flush=True)
            out[name] = {"command": "hydrolog " + " ".join(cmd), "simulated_s": seconds, "goal_s": goal,
                         "runs": runs, "cold": cold, "best_wall_s": min(r["wall_s"] for r in runs),
                         "best_cpu_s": min(r["cpu_s"] for r in runs)}
    out["machine"] = {"cpus": os.cpu_count(), "load_average": os.getloadavg()}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
