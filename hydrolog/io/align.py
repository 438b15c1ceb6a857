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
from typing import Callable, Mapping, Sequence

import numpy as np
import pandas as pd

from hydrolog.errors import LogReadError
from hydrolog.io.log import TIME_WENT_BACK, canonical_order
from hydrolog.io.scaled import ScaledArray, Steps, encode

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


@dataclass
class SpilledStream:
    """Samples of one channel kept out of memory (a reader's spill file), read back in pieces.

    channel : canonical column name
    n : number of samples
    read : ``read(lo, hi)`` -> (t (hi-lo,) float64 s, v (hi-lo,) float64 SI) of samples
        [lo, hi), fresh arrays each call
    lo, hi, where : as :class:`Stream`

    :func:`assemble` puts it on the reference clock :data:`CLOCK_BLOCK` samples at a time when
    its stamps are strictly increasing (:func:`place_spilled`), else loads it whole.
    """

    channel: str
    n: int
    read: Callable[[int, int], tuple[np.ndarray, np.ndarray]]
    lo: float = -np.inf
    hi: float = np.inf
    where: str = ""

    def load(self) -> Stream:
        t, v = self.read(0, self.n)
        return Stream(self.channel, t, v, self.lo, self.hi, self.where)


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


def place_spilled(s: SpilledStream, tr: np.ndarray, max_gap, out: np.ndarray,
                  issues: list[str]) -> int | None:
    """:func:`clean_stream` then :func:`onto_clock` of ``s`` into ``out`` (M,), reading ``s``
    :data:`CLOCK_BLOCK` samples at a time; returns n_unbridged, or None (nothing reported, ``out``
    to be overwritten) when its stamps are not strictly increasing: the caller loads it whole.

    The same values and issues as the whole-array path: with strictly increasing stamps
    clean_stream only counts NaN values and sets out-of-range ones to NaN, which is done per
    piece; onto_clock places each reference row from its two bracketing samples, which the window
    always holds (it keeps the last sample before the next row to place), and a row before or
    after the stream holds the stream's first or last sample, which the window holds then.
    """
    if s.n == 0:
        out[:] = np.nan
        return len(tr)
    n_nan = n_out = n_bad = 0
    worst = 0.0
    wt = wv = np.empty(0)                    # the window: samples not yet behind every placed row
    at = a = 0                               # samples read, reference rows placed
    while at < s.n or a < len(tr):
        if at < s.n:
            t, v = s.read(at, min(at + CLOCK_BLOCK, s.n))
            if not np.all(t[1:] > t[:-1]) or (at and not t[0] > last):
                return None
            last = t[-1]
            n_nan += int(np.count_nonzero(np.isnan(v)))
            with np.errstate(invalid="ignore"):
                bad = (v < s.lo) | (v > s.hi)
            if bad.any():
                vb = v[bad]
                k = int(np.argmax(np.abs(vb)))
                if n_out == 0 or abs(vb[k]) > abs(worst):
                    worst = float(vb[k])
                n_out += len(vb)
                v[bad] = np.nan
            at += len(t)
            if a == len(tr):
                continue                     # every row placed: the rest is only checked
            wt, wv = np.concatenate([wt, t]), np.concatenate([wv, v])
        b = len(tr) if at >= s.n else int(np.searchsorted(tr, wt[-1], side="right"))
        for c in range(a, b, CLOCK_BLOCK):
            d = min(c + CLOCK_BLOCK, b)
            n_bad += _onto_block(wt, wv, tr[c:d], max_gap, out[c:d])
        a = b
        if a < len(tr):
            k = max(int(np.searchsorted(wt, tr[a], side="left")) - 1, 0)
            wt, wv = wt[k:].copy(), wv[k:].copy()
    if n_nan:
        issues.append(f"{s.channel}: {n_nan} NaN value(s) kept as NaN")
    if n_out:
        issues.append(f"{s.channel}: {n_out} value(s) outside [{s.lo:g}, {s.hi:g}] "
                      f"(extreme {worst:g}) set to NaN")
    return n_bad


def _spacings(t: np.ndarray, scale: float):
    """The spacings ``np.diff(t).astype(float) / scale`` of t (N,), as (start, piece) pairs of
    at most :data:`CLOCK_BLOCK` values."""
    for a in range(0, len(t) - 1, CLOCK_BLOCK):
        yield a, np.diff(t[a:a + CLOCK_BLOCK + 1]).astype(float) / scale


def _kth_positive(t: np.ndarray, scale: float, k: int) -> float:
    """The k-th smallest (0-based) spacing of t, all of them positive and finite: a radix
    selection on their bit patterns (ordered as the values are), 16 bits a pass."""
    prefix = 0
    for shift in (48, 32, 16, 0):
        counts = np.zeros(1 << 16, np.int64)
        for _, d in _spacings(t, scale):
            key = d.view(np.int64)
            if shift < 48:
                key = key[(key >> (shift + 16)) == prefix]
            counts += np.bincount((key >> shift) & 0xFFFF, minlength=1 << 16)
        cum = np.cumsum(counts)
        b = int(np.searchsorted(cum, k, side="right"))      # the bin holding the k-th
        k -= int(cum[b - 1]) if b else 0
        prefix = (prefix << 16) | b
    return float(np.int64(prefix).view(np.float64))


def median_spacing(t: np.ndarray, scale: float = 1.0) -> float:
    """``float(np.median(np.diff(t).astype(float) / scale))`` for stamps t (N,), N >= 2 (a log's
    period), the same value; when every spacing is positive and finite it is found without
    holding the N - 1 spacings (numpy's median copies them twice): a log's table is then the
    largest array in memory.  ``scale``: 1e9 for int64 ns stamps, 1.0 for seconds."""
    m = len(t) - 1
    if m <= CLOCK_BLOCK or not all(bool(np.all((d > 0) & np.isfinite(d))) for _, d in _spacings(t, scale)):
        return float(np.median(np.diff(t).astype(float) / scale))
    mid = [_kth_positive(t, scale, k) for k in ((m // 2 - 1, m // 2) if m % 2 == 0 else (m // 2,))]
    return float(np.mean(np.array(mid)))                   # as np.median takes the middle one(s)


def _report_gaps(ref: np.ndarray, ns: bool, reference: str, issues: list[str]) -> None:
    """Gaps in the reference clock: spacings above 1.5 x the median period (module notes)."""
    if len(ref) <= 2:
        return
    scale = 1e9 if ns else 1.0
    period = median_spacing(ref, scale)
    n_big, k, longest = 0, 0, -np.inf
    for a, d in _spacings(ref, scale):
        n_big += int(np.count_nonzero(d > 1.5 * period))
        j = int(np.argmax(d))
        if d[j] > longest or (np.isnan(d[j]) and not np.isnan(longest)):
            k, longest = a + j, d[j]
    if n_big:
        t_at = float(ref[k] - ref[0]) / scale
        issues.append(f"clock {reference}: {n_big} gap(s) wider than 1.5 x the "
                      f"{period:.4g} s period, longest {longest:.4g} s at t = {t_at:.4g} s; "
                      "rows are not filled in")


def assemble(streams: dict[str, Stream], reference: str, max_gap: float, *, ns: bool,
             issues: list[str], source: str = "log", rebase: bool = True,
             lazy: Sequence[tuple[Sequence[str], Callable[[], dict[str, Stream | SpilledStream]]]] = (),
             compact: Mapping[str, Steps] | None = None) -> tuple[pd.DataFrame, float]:
    """Canonical table from per-channel streams.

    streams : channel -> Stream (as the file holds them)
    reference : channel whose stamps are the rows
    max_gap : s, interpolation bound
    ns : stamps are int64 nanoseconds (else float seconds)
    rebase : t counts from the first row (else float stamps are kept as they are, for
        formats whose time row is already relative, so that t comes through bit-exact)
    issues : list the findings are appended to
    lazy : groups of (channel names, loader) whose streams are loaded one group at a time and
        released once placed, so that only one group's raw samples and the table are in memory;
        a loader may give :class:`SpilledStream` objects, placed a block at a time
    compact : channel -> the affine steps from integers to its values (a DBC signal's scaling
        and the map's :func:`hydrolog.io.channelmap.to_si`): each such channel is placed into a
        column of its own and kept as a :class:`hydrolog.io.scaled.ScaledArray` when the steps
        give back every value bit for bit (:func:`hydrolog.io.scaled.encode`), else as that
        float64 column; the others share one column-major float64 block, as without it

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
    r = eager.pop(reference)
    r = clean_stream(r.load() if isinstance(r, SpilledStream) else r, issues)
    ref = r.t
    if len(ref) == 0:
        raise LogReadError(f"{source}: channel {reference} ({r.where}) holds no samples")
    gap = int(round(max_gap * 1e9)) if ns else float(max_gap)
    _report_gaps(ref, ns, reference, issues)
    order = canonical_order(["t", *names_all])
    compact = dict(compact or {})
    # column-major: pandas' own block layout, so the DataFrame wraps it without a copy, each
    # column is contiguous, and a column's pages are touched only when it is filled
    shared = [c for c in order if c not in compact]
    out = np.empty((len(ref), len(shared)), order="F")
    col = {c: k for k, c in enumerate(shared)}
    own: dict[str, np.ndarray | ScaledArray] = {}     # the compact channels' columns

    def column(c: str) -> np.ndarray:
        return np.empty(len(ref)) if c in compact else out[:, col[c]]

    def keep(c: str, v: np.ndarray) -> None:
        if c in compact:
            arr = encode(v, compact[c])
            own[c] = v if arr is None else arr

    v = column(reference)
    v[:] = r.v
    keep(reference, v)
    in_t = not ns and ref.dtype == np.float64     # float stamps wait in t's column, then rebased
    if in_t:
        out[:, 0] = ref
        ref = out[:, 0]
    del r, v

    def place(batch: dict[str, Stream | SpilledStream]) -> None:
        for c in list(batch):
            s = batch.pop(c)                         # release each raw stream once placed
            v = column(c)
            n_bad = place_spilled(s, ref, gap, v, issues) if isinstance(s, SpilledStream) else None
            if n_bad is None:
                s = clean_stream(s.load() if isinstance(s, SpilledStream) else s, issues)
                _, n_bad = onto_clock(s.t, s.v, ref, gap, out=v)
            if n_bad:
                issues.append(f"{c}: {n_bad} row(s) further than {max_gap:g} s from any sample "
                              f"of {s.where or c}: NaN")
            keep(c, v)
            del s, v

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
    else:                                         # in place when ref is t's column
        t0 = float(ref[0])
        np.subtract(ref, t0 if rebase else 0.0, out=out[:, 0], dtype=float)
    del ref
    if not compact:
        return pd.DataFrame(out, columns=order, copy=False), t0
    # one block per compact column, the shared block's columns as views of it: nothing copied
    frame = pd.DataFrame({c: own[c] if c in own else out[:, col[c]] for c in order}, copy=False)
    return frame, t0
