"""Will a run fit?  Refuse a simulation whose log would not fit in memory, or a live run whose
record would not fit on disk, before it starts.

A simulated log is held whole in memory until it is written: its size is the number of
samples (``duration / sample_time + 1``) times what one sample costs, all columns, the
writer's buffers and the plant's per-sample records included.  :data:`BYTES_PER_SAMPLE` is
measured, not derived: ``hydrolog simulate paper_p2p --controller pid -o x.mcap`` peaks at
86 MB of RSS for 60 s and 129 MB for 600 s (2401 and 24001 samples), 2.0 kB per sample;
it is rounded up to 3 kB for the CSV writer's text and the other writers.  The limit is half the
memory the machine (or its cgroup) has available now, so that the run leaves room for the
rest of the machine; the message states the limit and the longest run that fits.

Live mode keeps its record on disk (a spill file, :mod:`hydrolog.io.spill`; memory holds a
chunk of rows whatever the duration), so a live ``--duration`` is checked against the free
space of the folder the spill and the log go to (:func:`check_disk`): the spill is exactly
``8 * columns`` bytes a sample; the log is written beside it at the end, measured at
1.9 x the spill as CSV and 2.4 x as MCAP (``live --can --emulate load_steps --duration 1200``,
30 columns: 240 B a sample in the spill, 452 B in the CSV, 571 B in the MCAP), so the check
asks for :data:`LOG_PER_SPILL` + 1 times the spill.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from hydrolog.errors import ConfigError

#: bytes of memory one simulated sample costs until the log is written (measured, see above)
BYTES_PER_SAMPLE = 3072
#: the share of the available memory a run may take
SHARE = 0.5
#: the log written at the end of a live run, bytes per byte of its spill (MCAP's, measured above)
LOG_PER_SPILL = 2.5


def available_memory() -> int | None:
    """Bytes of memory available now: /proc/meminfo's MemAvailable, bounded by the cgroup's
    limit (``memory.max - memory.current``) where there is one; None when unknown."""
    avail = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                avail = int(line.split()[1]) * 1024
                break
    except (OSError, ValueError, IndexError):
        pass
    if avail is None:
        try:
            avail = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError, AttributeError):
            avail = None
    cg = Path("/sys/fs/cgroup")
    try:
        limit = (cg / "memory.max").read_text().strip()
        if limit != "max":
            room = int(limit) - int((cg / "memory.current").read_text().strip())
            avail = room if avail is None else min(avail, room)
    except (OSError, ValueError):
        pass
    return avail


def check_fits(duration: float, sample_time: float, what: str = "--duration",
               bytes_per_sample: int = BYTES_PER_SAMPLE, available: int | None = None) -> int:
    """Refuse a run of ``duration`` s sampled every ``sample_time`` s that would not fit.

    Returns the number of samples.  ``available`` : bytes (default :func:`available_memory`).

    Raises
    ------
    ConfigError
        The run needs more than SHARE of the available memory; the message gives both figures
        and the longest duration that fits.
    """
    n = _samples(duration, sample_time, what)
    need = n * bytes_per_sample
    avail = available_memory() if available is None else available
    if avail is None:
        return n
    limit = SHARE * avail
    if need > limit:
        longest = limit / bytes_per_sample * sample_time
        raise ConfigError(f"{what} {duration:g} s is {n} samples at {sample_time * 1e3:g} ms, about "
                          f"{_size(need)} in memory; the limit is {_size(limit)} (half the {_size(avail)} "
                          f"available): the longest run that fits is about {longest:.0f} s; shorten it or "
                          f"split it into several runs")
    return n


def check_disk(duration: float, sample_time: float, row_bytes: int, folder, what: str = "--duration",
               with_log: bool = True, free: int | None = None) -> int:
    """Refuse a live run of ``duration`` s whose record would not fit in ``folder``'s free space.

    row_bytes : bytes of one sample in the spill; with_log : the log is written there too
    (:data:`LOG_PER_SPILL`); free : bytes (default ``shutil.disk_usage(folder).free``).
    Returns the number of samples.

    Raises
    ------
    ConfigError
        Not a finite duration > 0, or the record needs more than the free space (both figures
        and the longest run that fits in the message).
    """
    import shutil

    n = _samples(duration, sample_time, what)
    per_sample = row_bytes * (1 + (LOG_PER_SPILL if with_log else 0))
    if free is None:
        try:
            free = shutil.disk_usage(folder).free
        except OSError:
            return n
    need = n * per_sample
    if need > free:
        longest = free / per_sample * sample_time
        log = " and the log written beside it" if with_log else ""
        raise ConfigError(f"{what} {duration:g} s is {n} samples at {sample_time * 1e3:g} ms: its record on disk "
                          f"(the spill{log}) takes about {_size(need)}, {folder} has {_size(free)} free: the longest "
                          f"run that fits is about {longest:.0f} s")
    return n


def _samples(duration: float, sample_time: float, what: str) -> int:
    """Samples of a run of ``duration`` s sampled every ``sample_time`` s (ConfigError unless
    ``duration`` is finite and > 0)."""
    if not (math.isfinite(duration) and duration > 0):
        raise ConfigError(f"{what} must be a finite duration > 0 s, got {duration}")
    return int(duration / sample_time) + 1


def _size(b: float) -> str:
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if b >= scale:
            return f"{b / scale:.1f} {unit}"
    return f"{b / 1e3:.0f} kB"
