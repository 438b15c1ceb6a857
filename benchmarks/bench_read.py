"""Whole-process `hydrolog estimate` on 1 h logs in four formats, beside rosbags' own loop.

    nice python benchmarks/bench_read.py                    # makes the files (minutes), then times
    python benchmarks/bench_read.py --dir /tmp/b --reuse    # keep and reuse the 1 h files
    python benchmarks/bench_read.py --json out.json         # the figures (and each estimate) as JSON

The files: ``hydrolog simulate paper_p2p --load-mass 5 --duration 60`` (a 60 s simulated log,
40 Hz), tiled end to end to one hour with continuous time and written as hydrolog CSV; then
``hydrolog convert`` makes the MCAP, the ROS 1 bag and the ROS 2 sqlite3 bag of it (and, with
``--formats ...,ros2-mcap``, a ROS 2 bag in MCAP storage).  Each file
is timed as one whole ``hydrolog estimate FILE --json`` process (interpreter start, imports,
read, estimate, output) under ``/usr/bin/time -v`` for the wall time, the CPU time (user +
sys: what a shared machine's load changes least) and the peak RSS (with the
estimator's own time from its JSON), and as a process that only reads it (``read_log``); beside it,
in the same run, rosbags' deserialize-all loop (``AnyReader`` open, ``deserialize`` every
message) on the same file, also as a whole process: the ratio of the two is what a shared
machine's load does not change much.  The load average is printed with the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FILES = {"csv": "hour.csv", "mcap": "hour.mcap", "bag": "hour.bag", "ros2-sqlite3": "hour_ros2",
         "ros2-mcap": "hour_ros2_mcap"}
DEFAULT_FORMATS = ("csv", "mcap", "bag", "ros2-sqlite3")   # ros2-mcap on request (--formats)

READ_ONLY = """
import sys
from hydrolog.io import read_log
read_log(sys.argv[1])
"""

ROSBAGS_LOOP = """
import sys
from pathlib import Path
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore
p = Path(sys.argv[1])
store = get_typestore(Stores.ROS1_NOETIC if p.suffix == ".bag" else Stores.ROS2_HUMBLE)
n = 0
with AnyReader([p], default_typestore=store) as r:
    for conn, stamp, raw in r.messages():
        r.deserialize(raw, conn.msgtype)
        n += 1
print(n)
"""


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def hydrolog(*args, check=True, capture=True) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hydrolog.cli.main", *args], env=_env(), check=check,
                          capture_output=capture, text=True)


def tile_to_hour(src: Path, dst: Path, hours: float) -> int:
    """The simulated log repeated end to end (continuous time at its median period) to ``hours``."""
    import numpy as np
    import pandas as pd

    sys.path.insert(0, str(ROOT))
    from hydrolog.io import Log, read_log, write_log

    base = read_log(src)
    fr = base.frame
    ts = float(np.median(np.diff(fr["t"])))
    n = int(round(hours * 3600 / ts)) + 1
    big = pd.concat([fr] * int(np.ceil(n / len(fr))), ignore_index=True).iloc[:n].reset_index(drop=True)
    big["t"] = np.arange(n) * ts
    write_log(Log(big, base.meta), dst)
    return n


def make_files(d: Path, hours: float, reuse: bool, formats=DEFAULT_FORMATS) -> dict[str, Path]:
    paths = {k: d / v for k, v in FILES.items()}
    if reuse and all(paths[f].exists() for f in formats):
        return paths
    t0 = time.perf_counter()
    if not (reuse and paths["csv"].exists()):
        base = d / "base60.csv"
        hydrolog("simulate", "paper_p2p", "--load-mass", "5", "--duration", "60", "--seed", "1", "-o", str(base))
        rows = tile_to_hour(base, paths["csv"], hours)
        print(f"made {paths['csv']}: {rows} rows ({time.perf_counter() - t0:.0f} s)", flush=True)
    for fmt in formats:
        if fmt == "csv" or (reuse and paths[fmt].exists()):
            continue
        t1 = time.perf_counter()
        extra = ["--format", fmt] if fmt.startswith("ros2") else []
        hydrolog("convert", str(paths["csv"]), "-o", str(paths[fmt]), *extra)
        print(f"made {paths[fmt]} ({time.perf_counter() - t1:.0f} s)", flush=True)
    return paths


def size_mb(p: Path) -> float:
    return (sum(x.stat().st_size for x in p.iterdir()) if p.is_dir() else p.stat().st_size) / 2**20


def timed(cmd: list[str]) -> tuple[float, float, str, float]:
    """(wall s, peak RSS MB, stdout, CPU s = user + sys) of one whole process under /usr/bin/time -v."""
    res = subprocess.run(["/usr/bin/time", "-v", *cmd], env=_env(), capture_output=True, text=True)
    if res.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{res.stderr[-3000:]}")
    m = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): (?:(\d+):)?(\d+):([\d.]+)", res.stderr)
    wall = int(m.group(1) or 0) * 3600 + int(m.group(2)) * 60 + float(m.group(3))
    rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", res.stderr).group(1)) / 1024
    cpu = sum(float(re.search(rf"{k} time \(seconds\): ([\d.]+)", res.stderr).group(1)) for k in ("User", "System"))
    return wall, rss, res.stdout, cpu


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dir", type=Path, default=None, help="folder for the 1 h files (default: a temporary one)")
    ap.add_argument("--reuse", action="store_true", help="use the files in --dir when they are there")
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--formats", default=",".join(DEFAULT_FORMATS),
                    help="comma-separated subset of " + ",".join(FILES))
    ap.add_argument("--no-rosbags", action="store_true", help="skip rosbags' loop")
    ap.add_argument("--json", type=Path, default=None, help="write the figures and estimates here")
    args = ap.parse_args(argv)
    d = args.dir or Path(tempfile.mkdtemp(prefix="bench_read_"))
    d.mkdir(parents=True, exist_ok=True)
    paths = make_files(d, args.hours, args.reuse, args.formats.split(","))
    py = sys.executable
    rows, out = [], {"machine": f"{platform.node()} {platform.machine()}, {os.cpu_count()} CPUs",
                     "python": platform.python_version(), "runs": {}}
    for fmt in args.formats.split(","):
        p = paths[fmt]
        load0 = os.getloadavg()[0]
        wall, rss, stdout, cpu = timed([py, "-m", "hydrolog.cli.main", "estimate", str(p), "--json"])
        stats = json.loads(stdout)
        rwall, rrss, _, rcpu = timed([py, "-c", READ_ONLY, str(p)])
        rb = (None, None, None)
        if fmt != "csv" and not args.no_rosbags:
            rbw, rbr, _, rbc = timed([py, "-c", ROSBAGS_LOOP, str(p)])
            rb = (rbw, rbr, rbc)
        load1 = os.getloadavg()[0]
        est_own = stats["log_seconds"] / stats["log_seconds_per_s"] if "log_seconds" in stats else \
            (stats["command"]["log_seconds_per_s"] * stats["command"]["wall_s"]) / stats["log_seconds_per_s"]
        run = {"file": str(p), "size_mb": size_mb(p), "estimate_wall_s": wall, "estimate_peak_rss_mb": rss,
               "estimate_cpu_s": cpu, "read_wall_s": rwall, "read_peak_rss_mb": rrss, "read_cpu_s": rcpu,
               "estimator_own_s": est_own, "rosbags_wall_s": rb[0], "rosbags_peak_rss_mb": rb[1],
               "rosbags_cpu_s": rb[2], "load": [load0, load1],
               "mass_kg": stats["mass_kg"], "ci95_kg": stats["ci95_kg"],
               "segments_mass_kg": [s["mass_kg"] for s in stats["segments"]], "stats": stats}
        out["runs"][fmt] = run
        ratio = f"{wall / rb[0]:.2f} ({cpu / rb[2]:.2f})" if rb[0] else "-"
        rratio = f"{rwall / rb[0]:.2f} ({rcpu / rb[2]:.2f})" if rb[0] else "-"
        rows.append(f"| 1 h {fmt} ({run['size_mb']:.0f} MB) | {wall:.1f} s ({cpu:.1f}) | {rss:.0f} MB | "
                    f"{est_own:.1f} s | {rwall:.1f} s ({rcpu:.1f}) | {rrss:.0f} MB | "
                    + (f"{rb[0]:.1f} s ({rb[2]:.1f}) | {rb[1]:.0f} MB | {ratio} | {rratio}" if rb[0] else
                       "- | - | - | -")
                    + f" | {load0:.1f}-{load1:.1f} |")
        print(rows[-1], f"  mass {stats['mass_kg']!r} kg", flush=True)
    print(f"\nmachine: {out['machine']}, Python {out['python']}")
    print("wall seconds, (CPU seconds: user + sys) in brackets")
    print("| file | `hydrolog estimate` | peak RSS | of which the estimator | read alone | peak RSS | "
          "rosbags loop | its peak RSS | estimate / loop | read / loop | load |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    print("\n".join(rows))
    if args.json:
        args.json.write_text(json.dumps(out, indent=1, default=str))


if __name__ == "__main__":
    main()
