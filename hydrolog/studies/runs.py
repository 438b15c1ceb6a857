"""A study's runs, in worker processes, with a report after each (the CLI shows it as progress)."""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from typing import Callable

#: job keys that name a run in a progress line
_NAMES = ("controller", "scenario", "mass", "load_mass", "seed", "rig_seed")


def describe(job: dict) -> str:
    """``'pid paper_p2p mass 5 seed 3'``: the scalar keys of a job that tell runs apart."""
    bits = []
    for k in _NAMES:
        v = job.get(k)
        if isinstance(v, (str, int, float)) and not isinstance(v, bool):
            bits.append(str(v) if k in ("controller", "scenario") else f"{k} {v:g}")
    return " ".join(bits) or "run"


def run_all(fn, jobs_list: list, jobs: int, on_run: Callable[[int, int, dict], None] | None = None) -> list:
    """``[fn(job) for job in jobs_list]`` in up to ``jobs`` processes, in order; ``on_run(done,
    total, job)`` after each run."""
    total = len(jobs_list)
    out = []
    if jobs <= 1 or total <= 1:
        results = map(fn, jobs_list)
        ex = None
    else:
        ex = ProcessPoolExecutor(max_workers=min(jobs, total))
        results = ex.map(fn, jobs_list)
    try:
        for k, (job, res) in enumerate(zip(jobs_list, results), 1):
            out.append(res)
            if on_run is not None:
                on_run(k, total, job)
    finally:
        if ex is not None:
            ex.shutdown()
    return out
