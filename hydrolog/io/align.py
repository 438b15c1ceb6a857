"""Asynchronous channels onto one clock, with every irregularity found and reported.

Readers hand over one :class:`Stream` per canonical channel (its own stamps, its values in
SI).  :func:`assemble` puts them on the reference channel's clock (the joint angles' by
default) and returns the canonical table plus the list of issues.  The policy, stated once:

- a clock that went back (a stretch of at least :data:`CLOCK_JUMP_SAMPLES` stamps behind the
  latest one already seen, as after a clock reset): that stretch is dropped (the first sample
  at each time is kept, as for repeated stamps) and the value where the stream resumes is set
  to NaN, so that the data on either side are never joined as if continuous (the estimator
  restarts its filters after a NaN); reported with the jump, where and how many samples;
  sorting would interleave the two stretches into a trajectory the arm never took;
- out-of-order stamps (a few, as from reordered messages): the stream is sorted by stamp
  (stable); reported with the count;
- repeated stamps: the first sample at a stamp is kept, the others dropped; reported;
- NaN values: kept as NaN (the estimator holds through them); reported with the count;
- out-of-range values (outside the map entry's or the channel kind's plausible range): set
  to NaN; reported with the count and the extreme value;
- other channels on the reference clock: a sample at exactly the reference stamp is taken
  as it is (so synchronous logs come through bit-exact); otherwise linear interpolation
  between the two neighbouring samples when they are at most ``max_gap`` apart, and holding
  the first / last sample for at most ``max_gap`` before / after the stream; anything
  further is NaN, reported with the count;
- gaps in the reference clock (a spacing above 1.5 times the median period) are reported
  with their count and the longest; rows are not invented.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import pandas as pd

from hydrolog.errors import LogReadError
from hydrolog.io.log import TIME_WENT_BACK, canonical_order

#: stamps behind the latest one seen, in a row, that make a clock jump rather than reordering
CLOCK_JUMP_SAMPLES = 3


@dataclass
class Stream:
    """Samples of one channel as the file holds them.

    channel : canonical column name
    t : ndarray (N,), stamps: int64 ns (ROS) or float64 s (MAT, CSV, CAN)
    v : ndarray (N,), float64, SI unit
    lo, hi : plausible range (SI); values outside become NaN
    where : where it came from (topic and field...), for messages
    """

    channel: str
    t: np.ndarray
    v: np.ndarray
    lo: float = -np.inf
    hi: float = np.inf
    where: str = ""


def clean_stream(s: Stream, issues: list[str]) -> Stream:
    """Sort, de-duplicate, range-check one stream (policy in the module docstring)."""
    t = np.asarray(s.t)
    v = np.asarray(s.v, dtype=float)
    if len(t) != len(v):
        raise LogReadError(f"{s.channel}: {len(t)} stamps but {len(v)} values")
    if len(t) > 1 and not np.all(t[1:] > t[:-1]):   # strictly increasing: nothing to do here
        t, v = _drop_clock_jumps(s.channel, t, v, issues)
        d = np.diff(t)
        n_back = int(np.count_nonzero(d < 0))
        if n_back:
            order = np.argsort(t, kind="stable")
            t, v = t[order], v[order]
            issues.append(f"{s.channel}: {n_back} out-of-order stamp(s); sorted by stamp")
        keep = np.ones(len(t), bool)
        keep[1:] = np.diff(t) != 0
        n_rep = int(len(t) - keep.sum())
        if n_rep:
            t, v = t[keep], v[keep]
            issues.append(f"{s.channel}: {n_rep} repeated stamp(s); kept the first sample of each")
    n_nan = int(np.count_nonzero(np.isnan(v)))
    if n_nan:
        issues.append(f"{s.channel}: {n_nan} NaN value(s) kept as NaN")
    with np.errstate(invalid="ignore"):
        out = (v < s.lo) | (v > s.hi)
    n_out = int(np.count_nonzero(out))
    if n_out:
        worst = v[out][np.argmax(np.abs(v[out]))]
        issues.append(f"{s.channel}: {n_out} value(s) outside [{s.lo:g}, {s.hi:g}] "
                      f"(extreme {worst:g}) set to NaN")
        v = v.copy()
        v[out] = np.nan
    return Stream(s.channel, t, v, s.lo, s.hi, s.where)


def _drop_clock_jumps(channel, t, v, issues):
    """Drop each stretch of stamps behind the latest seen that is a clock jump (module notes)."""
    run_max = np.maximum.accumulate(t)
    behind = np.zeros(len(t), bool)
    behind[1:] = t[1:] <= run_max[:-1]
    if not behind.any():
        return t, v
    edges = np.flatnonzero(np.diff(np.r_[0, behind.astype(np.int8), 0]))
    drop = np.zeros(len(t), bool)
    mark = []
    unit = 1e-9 if np.issubdtype(t.dtype, np.integer) else 1.0
    for a, b in zip(edges[::2], edges[1::2]):
        if b - a < CLOCK_JUMP_SAMPLES:
            continue  # a few reordered stamps: sorted below
        drop[a:b] = True
        back = float(run_max[a - 1] - t[a]) * unit
        at = float(run_max[a - 1] - t[0]) * unit
        issues.append(f"{channel}: {TIME_WENT_BACK} {back:.4g} s after {at:.4g} s; the {b - a} sample(s) until "
                      f"it passed that time again were dropped and the value where it resumed set to NaN "
                      f"(a break, not a motion)")
        if b < len(t):
            mark.append(b)
    if not drop.any():
        return t, v
    v = v.copy()
    v[mark] = np.nan
    return t[~drop], v[~drop]


#: reference rows placed together by :func:`onto_clock` (its index arrays are this long)
CLOCK_BLOCK = 65536


def onto_clock(ts: np.ndarray, vs: np.ndarray, tr: np.ndarray, max_gap,
               out: np.ndarray | None = None) -> tuple[np.ndarray, int]:
    """Values of (ts, vs) at the reference stamps ``tr``; returns (values (M,), n_unbridged).

    ``ts`` sorted strictly increasing; stamps and ``max_gap`` in the same unit.  Exact stamp
    matches are copied; interior points are interpolated linearly when the bracketing
    samples are at most ``max_gap`` apart; points before / after the stream hold the end
    sample for at most ``max_gap``; everything else is NaN (counted).  ``out`` (M,), when
    given, receives the values (a table's column); the reference rows are taken
    :data:`CLOCK_BLOCK` at a time, each row on its own, so the result does not depend on it.
    """
    if out is None:
        out = np.empty(len(tr))
    if ts is tr or (len(ts) == len(tr) and np.array_equal(ts, tr)):
        out[:] = vs                                     # the reference's own clock: every stamp exact
        return out, 0
    if len(ts) == 0:
        out[:] = np.nan
        return out, len(tr)
    n_bad = 0
    for a in range(0, len(tr), CLOCK_BLOCK):
        n_bad += _onto_block(ts, vs, tr[a:a + CLOCK_BLOCK], max_gap, out[a:a + CLOCK_BLOCK])
    return out, n_bad


def _onto_block(ts, vs, tr, max_gap, out) -> int:
    """:func:`onto_clock` on the rows ``tr`` (into ``out``, same length); returns n_unbridged."""
    out[:] = np.nan
    j = np.searchsorted(ts, tr, side="left")           # ts[j-1] < tr <= ts[j]
    jc = np.minimum(j, len(ts) - 1)
    exact = (j < len(ts)) & (ts[jc] == tr)
    out[exact] = vs[jc[exact]]
    filled = exact.copy()
    inner = np.flatnonzero(~exact & (j > 0) & (j < len(ts)))
    if len(inner):
        lo_i, hi_i = j[inner] - 1, j[inner]
        span = ts[hi_i] - ts[lo_i]                          # differences first: int64 ns exact
        ok = span <= max_gap
        w = (tr[inner] - ts[lo_i]).astype(float) / span.astype(float)
        val = vs[lo_i] + w * (vs[hi_i] - vs[lo_i])         # linear interpolation
        out[inner[ok]] = val[ok]
        filled[inner[ok]] = True
    hold_b = ~exact & (j == 0) & ((ts[0] - tr) <= max_gap)
    out[hold_b] = vs[0]
    hold_a = ~exact & (j >= len(ts)) & ((tr - ts[-1]) <= max_gap)
    out[hold_a] = vs[-1]
    filled |= hold_b | hold_a
    return int(len(tr) - np.count_nonzero(filled))


def _report_gaps(ref: np.ndarray, ns: bool, reference: str, issues: list[str]) -> None:
    """Gaps in the reference clock: spacings above 1.5 x the median period (module notes)."""
    if len(ref) <= 2:
        return
    d = np.diff(ref).astype(float) / (1e9 if ns else 1.0)
    period = float(np.median(d))
    big = d > 1.5 * period
    if big.any():
        k = int(np.argmax(d))
        t_at = float(ref[k] - ref[0]) / (1e9 if ns else 1.0)
        issues.append(f"clock {reference}: {int(big.sum())} gap(s) wider than 1.5 x the "
                      f"{period:.4g} s period, longest {d[k]:.4g} s at t = {t_at:.4g} s; "
                      "rows are not filled in")


def assemble(streams: dict[str, Stream], reference: str, max_gap: float, *, ns: bool,
             issues: list[str], source: str = "log", rebase: bool = True,
             lazy: Sequence[tuple[Sequence[str], Callable[[], dict[str, Stream]]]] = ()
             ) -> tuple[pd.DataFrame, float]:
    """Canonical table from per-channel streams.

    streams : channel -> Stream (as the file holds them)
    reference : channel whose stamps are the rows
    max_gap : s, interpolation bound
    ns : stamps are int64 nanoseconds (else float seconds)
    rebase : t counts from the first row (else float stamps are kept as they are, for
        formats whose time row is already relative, so that t comes through bit-exact)
    issues : list the findings are appended to
    lazy : groups of (channel names, loader) whose streams are loaded one group at a time and
        released once placed, so that only one group's raw samples and the table are in memory

    Returns (frame with ``t`` (s) and one column per stream in canonical order, the first
    reference stamp in s).
    """
    groups = [(list(names), load) for names, load in lazy]
    eager = dict(streams)
    if reference not in eager:
        for k, (names, load) in enumerate(groups):
            if reference in names:
                eager.update(load())
                del groups[k]
                break
        else:
            raise LogReadError(f"{source}: reference channel {reference} not found")
    names_all = list(eager) + [c for names, _ in groups for c in names]
    r = clean_stream(eager.pop(reference), issues)
    ref = r.t
    if len(ref) == 0:
        raise LogReadError(f"{source}: channel {reference} ({r.where}) holds no samples")
    gap = int(round(max_gap * 1e9)) if ns else float(max_gap)
    _report_gaps(ref, ns, reference, issues)
    order = canonical_order(["t", *names_all])
    # column-major: pandas' own block layout, so the DataFrame wraps it without a copy, each
    # column is contiguous, and a column's pages are touched only when it is filled
    out = np.empty((len(ref), len(order)), order="F")
    col = {c: k for k, c in enumerate(order)}
    out[:, col[reference]] = r.v
    del r

    def place(batch: dict[str, Stream]) -> None:
        for c in list(batch):
            s = clean_stream(batch.pop(c), issues)   # release each raw stream once placed
            _, n_bad = onto_clock(s.t, s.v, ref, gap, out=out[:, col[c]])
            if n_bad:
                issues.append(f"{c}: {n_bad} row(s) further than {max_gap:g} s from any sample "
                              f"of {s.where or c}: NaN")
            del s

    place(eager)
    for names, load in groups:
        batch = load()
        missing = [c for c in names if c not in batch]
        if missing:
            raise LogReadError(f"{source}: channels {', '.join(missing)} promised but not loaded")
        place(batch)
    if ns:                                        # t last, from the reference stamps
        out[:, 0] = (ref - ref[0]).astype(float) / 1e9
        t0 = float(ref[0]) / 1e9
    else:
        np.subtract(ref, float(ref[0]) if rebase else 0.0, out=out[:, 0], dtype=float)
        t0 = float(ref[0])
    del ref
    frame = pd.DataFrame(out, columns=order, copy=False)
    return frame, t0
