"""Will a run fit in memory?  Refuse a simulation whose log would not, before it starts.

A simulated log is held whole in memory until it is written: its size is the number of
samples (``duration / sample_time + 1``) times what one sample costs, all columns, the
writer's buffers and the plant's per-sample records included.  :data:`BYTES_PER_SAMPLE` is
measured, not derived: ``hydrolog simulate paper_p2p --controller pid -o x.mcap`` peaks at
86 MB of RSS for 60 s and 129 MB for 600 s (2401 and 24001 samples), 2.0 kB per sample;
it is rounded up to 3 kB for the CSV writer's text and the other writers.  The limit is half the
memory the machine (or its cgroup) has available now, so that the run leaves room for the
rest of the machine; the message states the limit and the longest run that fits.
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
    if not (math.isfinite(duration) and duration > 0):
        raise ConfigError(f"{what} must be a finite duration > 0 s, got {duration}")
    n = int(duration / sample_time) + 1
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


def _size(b: float) -> str:
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if b >= scale:
            return f"{b / scale:.1f} {unit}"
    return f"{b / 1e3:.0f} kB"
