"""Batch over many simulated logs: -j 1, -j N and a Dask LocalCluster; same rows, and how fast.

Usage (from the repository root; run it with ``nice`` on a shared machine)::

    nice python benchmarks/bench_batch.py --logs 20 --duration 20 --jobs 2 --corrupt 1 [--keep DIR]

It simulates ``--logs`` runs of paper_p2p (payloads 0-7.5 kg, noise seeds 1..N, PID) into a
folder, replaces ``--corrupt`` of them with garbage, then runs ``hydrolog batch`` as a user
would (a subprocess each) with ``-j 1``, ``-j JOBS`` and ``--dask`` on a
``distributed.LocalCluster(n_workers=JOBS, threads_per_worker=1)``, and prints for each: wall
time, logs per second, exit code, rows written, the failures named, and whether summary.csv
and summary.json are byte-identical to the ``-j 1`` ones.  Not a test: figures depend on the
machine.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

MASSES = (0.0, 2.5, 5.0, 7.5)


def _simulate(args):
    k, duration, out = args
    from hydrolog.io import write_log
    from hydrolog.sim import load_scenario, simulate

    log = simulate(load_scenario("paper_p2p"), controller="pid", load_mass=MASSES[k % len(MASSES)],
                   duration=duration, seed=k + 1)
    write_log(log, Path(out) / f"p2p_{k:02d}.csv")
    return k


def _batch(logs: Path, out: Path, extra: list[str]) -> dict:
    cmd = [sys.executable, "-c", "import sys; from hydrolog.cli.main import main; sys.exit(main())",
           "batch", str(logs), "-o", str(out), *extra]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    data = json.loads((out / "summary.json").read_text()) if (out / "summary.json").exists() else {}
    return {"wall_s": wall, "exit": proc.returncode, "rows": data.get("n_ok"),
            "failures": [f["path"] for f in data.get("failures", [])],
            "stderr": proc.stderr.strip().splitlines()[-1:] if proc.stderr.strip() else []}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", type=int, default=20)
    ap.add_argument("--duration", type=float, default=20.0, help="s of simulated time per log")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--corrupt", type=int, default=1, help="how many logs to replace with garbage")
    ap.add_argument("--no-dask", action="store_true")
    ap.add_argument("--keep", type=Path, default=None, help="keep the logs and outputs here")
    a = ap.parse_args(argv)

    root = Path(a.keep) if a.keep else Path(tempfile.mkdtemp(prefix="bench_batch_"))
    logs = root / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(a.jobs) as pool:
        list(pool.map(_simulate, [(k, a.duration, str(logs)) for k in range(a.logs)]))
    print(f"simulated {a.logs} logs of {a.duration:g} s in {time.perf_counter() - t0:.1f} s -> {logs}")
    for k in range(a.corrupt):
        bad = logs / f"p2p_{a.logs - 1 - k:02d}.csv"
        bad.write_bytes(b"t,q1,q2\n0.0,\x00\x13\x37garbage\n")
        print(f"corrupted {bad}")

    runs = {"j1": ["-j", "1"], f"j{a.jobs}": ["-j", str(a.jobs)]}
    cluster = None
    if not a.no_dask:
        try:
            from distributed import LocalCluster
        except ImportError:
            print("dask not installed: skipping the Dask run (pip install -e '.[dask]')")
        else:
            cluster = LocalCluster(n_workers=a.jobs, threads_per_worker=1, dashboard_address=None)
            runs["dask"] = ["--dask", cluster.scheduler_address]
    results = {}
    try:
        for name, extra in runs.items():
            out = root / f"out_{name}"
            shutil.rmtree(out, ignore_errors=True)
            results[name] = _batch(logs, out, extra)
    finally:
        if cluster is not None:
            cluster.close()
    ref_csv = (root / "out_j1" / "summary.csv").read_bytes()
    ref_json = (root / "out_j1" / "summary.json").read_bytes()
    print(f"{'run':<6} {'wall s':>8} {'logs/s':>7} {'exit':>4} {'rows':>4}  identical-to-j1  failures")
    for name, r in results.items():
        same = ((root / f"out_{name}" / "summary.csv").read_bytes() == ref_csv
                and (root / f"out_{name}" / "summary.json").read_bytes() == ref_json)
        print(f"{name:<6} {r['wall_s']:8.1f} {a.logs / r['wall_s']:7.2f} {r['exit']:>4} {r['rows']!s:>4}  "
              f"{'yes' if same else 'NO':<15}  {', '.join(Path(f).name for f in r['failures']) or '-'}")
        if r["stderr"]:
            print(f"       stderr: {r['stderr'][0]}")
    if not a.keep:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
