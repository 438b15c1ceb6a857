"""Estimator replay speed: log seconds per CPU second on a 1 h log (goal >= 5000x), and its memory.

    python benchmarks/bench_estimate.py [--hours H] [--repeat N] [--per-sample-minutes M]

The 1 h log is the 30 s simulated P2P 5 kg sample log (sample_logs/p2p_5kg.csv) repeated
end to end with continuous time (40 Hz, 144 000 samples for 1 h).  Timed: the whole
``estimate_log`` call (filters, regressors, RLS, detection, interval, excitation, figures),
on one core; also the per-sample path (PayloadEstimator.update per sample, what live mode
and the simulator call) on a few minutes of it.  The machine's load average is printed,
because the team's machines are shared; the process CPU time is printed as well (log seconds
per CPU second is what one unshared core would give).  Memory: the process's peak RSS before
and after the first ``estimate_log`` call, and what its result holds (the per-sample trace): the
growth should be the result alone, whatever ``--hours`` (docs/kernel.md, "Bounded memory").
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import time
from pathlib import Path

import numpy as np
import pandas as pd

from hydrolog.estimation import estimate_log
from hydrolog.io import read_log
from hydrolog.io.log import Log
from hydrolog.rig import load_rig

SAMPLE = Path(__file__).resolve().parent.parent / "sample_logs" / "p2p_5kg.csv"


def long_log(hours: float) -> Log:
    base = read_log(SAMPLE)
    fr = base.frame
    ts = float(np.median(np.diff(fr["t"])))
    n_rep = int(np.ceil(hours * 3600 / (len(fr) * ts)))
    big = pd.concat([fr] * n_rep, ignore_index=True)
    big["t"] = np.arange(len(big)) * ts
    big = big.iloc[: int(round(hours * 3600 / ts)) + 1].reset_index(drop=True)
    return Log(big, base.meta.with_meta() if hasattr(base.meta, "with_meta") else base.meta)


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _current_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--per-sample-minutes", type=float, default=2.0)
    args = ap.parse_args(argv)
    rig = load_rig("lab4dof")
    log = long_log(args.hours)
    estimate_log(Log(log.frame.iloc[:400].reset_index(drop=True), log.meta), rig)  # load the compiled code
    rss0, cur0 = _peak_mb(), _current_mb()
    runs, cpus = [], []
    for _ in range(args.repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        res = estimate_log(log, rig)
        wall = time.perf_counter() - t0
        if not runs:
            rss1, held = _peak_mb(), _current_mb() - cur0
        runs.append(wall)
        cpus.append(time.process_time() - c0)
        print(f"vectorised: {log.duration:.0f} log s, {len(log)} samples in {wall:.2f} s: "
              f"{log.duration / wall:.0f} x real time, {len(log) / wall:.0f} samples/s "
              f"(m_hat {res.stats['mass_kg']:.3f} kg); CPU {cpus[-1]:.2f} s: "
              f"{log.duration / cpus[-1]:.0f} x real time per CPU second", flush=True)
    n = int(args.per_sample_minutes * 60 / rig.sample_time)
    short = Log(log.frame.iloc[:n].reset_index(drop=True), log.meta)
    t0 = time.perf_counter()
    estimate_log(short, rig, vectorised=False)
    wall_ps = time.perf_counter() - t0
    best = min(runs)
    out = {"log_seconds": log.duration, "samples": len(log), "best_wall_s": best,
           "log_seconds_per_wall_s": log.duration / best, "samples_per_s": len(log) / best,
           "best_cpu_s": min(cpus), "log_seconds_per_cpu_s": log.duration / min(cpus),
           "per_sample_path_log_seconds_per_wall_s": short.duration / wall_ps,
           "rss_before_mb": cur0, "peak_rss_before_mb": rss0, "peak_rss_after_mb": rss1,
           "peak_growth_mb": rss1 - cur0,
           "result_held_mb": held,
           "load_average": os.getloadavg(), "cpus": os.cpu_count()}
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
