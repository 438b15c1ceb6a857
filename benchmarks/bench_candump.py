"""Read a large candump log in bounded memory: peak RSS and read speed.

Makes a candump log of ``--size-mb`` (default 1024 MB) in a temporary folder (never committed)
from a block that hydrolog's CAN writer encodes with recipes/dbc/lab4dof.dbc (11 frames per
25 ms sample), repeated with shifted timestamps; then reads it with ``hydrolog.io.read_log`` in
a fresh child process and prints the file size, frames, rows, wall time, MB/s, frames/s, the
child's peak RSS (VmHWM: its own high-water mark, not the parent's) and the size of the decoded
table it returns (with how many of its columns are held compactly).  The reader parses the file
in blocks of lines and decodes the DBC signals in bulk (docs/reading.md, "candump .log"), spills
each DBC message's samples to a temporary file, and fills the table one signal at a time, a block
of its samples at a time, keeping each signal's column as its DBC integers where that gives back
every float64 value bit for bit (docs/reading.md, "Compact columns"; here all 22: every frame of
a sample carries the sample's stamp): the peak should be the interpreter with its imports, the
table, and a few MB of blocks.

    nice python benchmarks/bench_candump.py              # 1 GB (takes minutes)
    python benchmarks/bench_candump.py --size-mb 50      # a quick look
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
from pathlib import Path

import numpy as np
import pandas as pd


ROOT = Path(__file__).resolve().parent.parent


def block_lines(n_samples: int, tmp: Path) -> tuple[list[tuple[float, str]], float]:
    """candump lines of ``n_samples`` random rig samples: [(stamp, rest of line)], block length s."""
    from hydrolog.io import Log, LogMeta, write_log

    rng = np.random.default_rng(0)
    dt = 0.025
    t = np.arange(n_samples) * dt
    d = {"t": t}
    for p, lo, hi in (("q", -1.5, 1.5), ("pa", 0.0, 2.5e7), ("pb", 0.0, 2.5e7), ("u", -10, 10),
                      ("qref", -1.5, 1.5)):
        for i in range(1, 5):
            d[f"{p}{i}"] = rng.uniform(lo, hi, n_samples)
    d["ps"] = rng.uniform(7e6, 9e6, n_samples)
    d["m_true"] = np.full(n_samples, 5.0)
    path = tmp / "block.log"
    write_log(Log(pd.DataFrame(d), LogMeta(start_time=1.7e9)), path)
    out = []
    for line in path.read_text().splitlines():
        stamp, rest = line.split(")", 1)
        out.append((float(stamp[1:]), rest))
    path.unlink()
    path.with_name("block.meta.json").unlink(missing_ok=True)
    path.with_name("block.log.meta.json").unlink(missing_ok=True)
    return out, n_samples * dt


def make_log(path: Path, size_mb: float) -> int:
    """Write repeated blocks until the file reaches ``size_mb``; returns the frame count."""
    lines, span = block_lines(4000, path.parent)
    target = size_mb * 1024 * 1024
    frames = 0
    rep = 0
    with open(path, "w") as f:
        while f.tell() < target:
            off = rep * span
            f.write("".join(f"({ts + off:.6f}){rest}\n" for ts, rest in lines))
            frames += len(lines)
            rep += 1
    return frames


#: the process's own peak RSS in kB: VmHWM (Linux) is this process image's high-water mark;
#: ru_maxrss, the fallback, also counts the parent's RSS when the child was spawned by vfork
PEAK_KB = """
def peak_kb():
    import resource
    try:
        with open("/proc/self/status") as f:
            return next(int(l.split()[1]) for l in f if l.startswith("VmHWM:"))
    except (OSError, StopIteration):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
"""

CHILD = PEAK_KB + """
import json, resource, sys, time
import numpy as np
from hydrolog.io import read_log
t0 = time.perf_counter()
log = read_log(sys.argv[1])
wall = time.perf_counter() - t0
print(json.dumps({"wall_s": wall, "rows": len(log), "cols": log.frame.shape[1],
                  "table_bytes": int(log.frame.memory_usage(index=False).sum()),
                  "compact": sum(not isinstance(dt, np.dtype) for dt in log.frame.dtypes),
                  "peak_rss_kb": peak_kb(),
                  "cpu_s": resource.getrusage(resource.RUSAGE_SELF).ru_utime + resource.getrusage(resource.RUSAGE_SELF).ru_stime,
                  "issues": list(log.meta.issues)[:5]}))
"""


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size-mb", type=float, default=1024.0, help="size of the candump log to make")
    ap.add_argument("--keep", action="store_true", help="keep the temporary log (prints its path)")
    ap.add_argument("--log", type=Path, default=None, help="read this candump log instead of making one")
    ap.add_argument("--compare", type=Path, default=None, metavar="TREE",
                    help="also read it with the hydrolog of another source tree (e.g. a checkout of "
                         "main before a change), in the same run")
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="bench_candump_"))
    path = args.log or tmp / "big.log"
    t0 = time.perf_counter()
    if args.log is None:
        frames = make_log(path, args.size_mb)
    else:
        with open(path, "rb") as f:
            frames = sum(chunk.count(b"\n") for chunk in iter(lambda: f.read(2**24), b""))
    size = path.stat().st_size
    print(f"log {path} : {size / 2**20:.1f} MB, {frames} frames ({time.perf_counter() - t0:.1f} s); "
          f"load average {os.getloadavg()[0]:.1f}", flush=True)
    for tree in ([args.compare] if args.compare else []):
        env = {**os.environ, "PYTHONPATH": str(Path(tree).resolve())}
        res = subprocess.run([sys.executable, "-c", CHILD, str(path)], capture_output=True, text=True, env=env,
                             cwd=tmp)
        r = json.loads(res.stdout.strip().splitlines()[-1])
        print(f"[{tree}] read in {r['wall_s']:.1f} s: {size / 2**20 / r['wall_s']:.2f} MB/s, "
              f"{r['cpu_s']:.1f} CPU s: {size / 2**20 / r['cpu_s']:.2f} MB per CPU second, "
              f"peak RSS {r['peak_rss_kb'] / 1024:.0f} MB", flush=True)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    base = subprocess.run([sys.executable, "-c", PEAK_KB + "import hydrolog.io, can, cantools, pandas;"
                           "print(peak_kb())"], capture_output=True, text=True, check=True, env=env)
    res = subprocess.run([sys.executable, "-c", CHILD, str(path)], capture_output=True, text=True, env=env, cwd=tmp)
    if res.returncode != 0:
        print(res.stderr, file=sys.stderr)
        sys.exit(1)
    r = json.loads(res.stdout.strip().splitlines()[-1])
    peak = r["peak_rss_kb"] / 1024
    base_mb = int(base.stdout.strip()) / 1024
    table = r["table_bytes"] / 2**20
    print(f"read {r['rows']} rows x {r['cols']} columns in {r['wall_s']:.1f} s: "
          f"{size / 2**20 / r['wall_s']:.2f} MB/s, {frames / r['wall_s']:.0f} frames/s; "
          f"{r['cpu_s']:.1f} CPU s (imports included): {size / 2**20 / r['cpu_s']:.2f} MB per CPU second; "
          f"load average now {os.getloadavg()[0]:.1f}")
    print(f"peak RSS {peak:.0f} MB (interpreter and imports alone {base_mb:.0f} MB); decoded table "
          f"{table:.0f} MB ({r['compact']} of {r['cols']} columns compact); peak above imports = {(peak - base_mb) / max(table, 1e-9):.2f} x the table, "
          f"{(peak - base_mb) / (size / 2**20):.3f} x the file")
    if r["issues"]:
        print("reader issues:", *r["issues"], sep="\n  ")
    if args.keep or args.log is not None:
        print(f"kept {path}")
    else:
        path.unlink()
    if not any(tmp.iterdir()):
        tmp.rmdir()


if __name__ == "__main__":
    main()
