"""Simulator speed: simulated seconds per wall-clock second on paper_p2p (PID, the lab's rig).

    python benchmarks/bench_sim.py [--duration S] [--repeat N]

Prints one line per run and the best figure; the plant's substep (1 ms) dominates.
"""

from __future__ import annotations

import argparse
import time

from hydrolog.sim import simulate


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=120.0, help="simulated seconds per run")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--load-mass", type=float, default=5.0)
    args = ap.parse_args(argv)
    best = 0.0
    for k in range(args.repeat):
        t0 = time.perf_counter()
        log = simulate("paper_p2p", load_mass=args.load_mass, duration=args.duration, seed=k)
        wall = time.perf_counter() - t0
        rate = log.duration / wall
        best = max(best, rate)
        print(f"run {k}: {log.duration:.1f} simulated s in {wall:.2f} wall s: {rate:.2f} sim s / wall s "
              f"({len(log) / wall:.0f} samples/s, {log.duration / 1e-3 / wall:.0f} plant substeps/s)")
    print(f"paper_p2p: {best:.2f} simulated seconds per wall second (best of {args.repeat})")


if __name__ == "__main__":
    main()
