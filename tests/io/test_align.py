"""Time alignment: exact copies, bounded interpolation, and every irregularity reported."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hydrolog.io.align import Stream, assemble, clean_stream, onto_clock


def reference_onto_clock(ts, vs, tr, max_gap):
    """Textbook per-point version of :func:`onto_clock` (the test's independent reference)."""
    out = []
    for t in tr:
        hits = np.flatnonzero(ts == t)
        if len(hits):
            out.append(vs[hits[0]])
            continue
        before = np.flatnonzero(ts < t)
        after = np.flatnonzero(ts > t)
        if len(before) and len(after):
            i, j = before[-1], after[0]
            out.append(vs[i] + (t - ts[i]) / (ts[j] - ts[i]) * (vs[j] - vs[i])
                       if ts[j] - ts[i] <= max_gap else np.nan)
        elif len(after):
            out.append(vs[after[0]] if ts[after[0]] - t <= max_gap else np.nan)
        else:
            out.append(vs[before[-1]] if t - ts[before[-1]] <= max_gap else np.nan)
    return np.array(out)


@given(st.lists(st.integers(0, 2000), min_size=1, max_size=40, unique=True),
       st.lists(st.integers(-100, 2100), min_size=1, max_size=40, unique=True),
       st.integers(1, 300))
def test_onto_clock_matches_the_textbook_version(ts, tr, gap):
    ts = np.array(sorted(ts), dtype=np.int64)
    tr = np.array(sorted(tr), dtype=np.int64)
    vs = np.sin(ts / 100.0)
    got, n_bad = onto_clock(ts, vs, tr, gap)
    want = reference_onto_clock(ts, vs, tr, gap)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)
    assert n_bad == int(np.isnan(want).sum())


@pytest.mark.parametrize("block", [1, 3, 64])
def test_onto_clock_in_blocks_into_a_table_column_is_bit_identical(block, monkeypatch):
    from hydrolog.io import align

    rng = np.random.default_rng(block)
    ts = np.sort(rng.choice(10_000, 300, replace=False)).astype(float)
    tr = np.sort(rng.choice(np.arange(-50, 10_050), 400, replace=False)).astype(float)
    vs = rng.normal(size=len(ts))
    want, n_want = onto_clock(ts, vs, tr, 40.0)
    monkeypatch.setattr(align, "CLOCK_BLOCK", block)
    table = np.zeros((len(tr), 3))
    got, n_got = onto_clock(ts, vs, tr, 40.0, out=table[:, 1])
    assert n_got == n_want and np.shares_memory(got, table)
    assert want.tobytes() == np.ascontiguousarray(table[:, 1]).tobytes()
    assert not table[:, [0, 2]].any()


def test_exact_stamps_copy_bit_for_bit():
    ts = np.arange(10) * 25_000_000 + 1_700_000_000_000_000_000
    vs = np.random.default_rng(1).normal(size=10)
    got, n = onto_clock(ts, vs, ts, 10**8)
    assert n == 0 and np.array_equal(got, vs)


def test_clean_stream_reports_and_fixes():
    issues = []
    s = Stream("pa1", np.array([0.0, 2.0, 1.0, 1.0, 3.0]), np.array([1.0, 2.0, 3.0, 4.0, 1e12]),
               lo=0.0, hi=1e8)
    c = clean_stream(s, issues)
    np.testing.assert_array_equal(c.t, [0.0, 1.0, 2.0, 3.0])
    np.testing.assert_array_equal(c.v[:3], [1.0, 3.0, 2.0])
    assert np.isnan(c.v[3])
    text = " | ".join(issues)
    assert "1 out-of-order" in text and "1 repeated" in text and "outside [0, 1e+08]" in text


def test_assemble_reports_gaps_and_unbridged_rows():
    t = np.r_[np.arange(10), np.arange(15, 20)] * 0.025
    p_t = np.r_[np.arange(0, 4), np.arange(12, 20)] * 0.025
    issues = []
    frame, t0 = assemble({"q1": Stream("q1", t, np.ones_like(t)),
                          "pa1": Stream("pa1", p_t, np.arange(len(p_t), dtype=float))},
                         "q1", 0.05, ns=False, issues=issues, rebase=False)
    text = " | ".join(issues)
    assert "clock q1: 1 gap(s)" in text and "longest 0.15 s" in text
    assert int(np.isnan(frame["pa1"]).sum()) == 6     # rows 4..9 sit in the pressure gap
    assert "pa1: 6 row(s) further than 0.05 s" in text
    np.testing.assert_array_equal(frame["t"], t)


def test_reference_without_samples():
    from hydrolog.errors import LogReadError

    with pytest.raises(LogReadError, match="holds no samples"):
        assemble({"q1": Stream("q1", np.array([]), np.array([]))}, "q1", 0.1, ns=False, issues=[])


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(0, 300), st.sampled_from([1, 2, 5, 64]),
       st.sampled_from(["increasing", "repeated", "backwards"]))
def test_spilled_streams_place_as_the_whole_arrays_do(seed, n, block, kind):
    """A stream read back in pieces gives the same table (bit for bit) and the same issues as
    the same stream in memory, for any piece size: dense, sparse, shorter or longer than the
    reference, with NaN and out-of-range values, and falling back when stamps do not increase."""
    from hydrolog.io import align
    from hydrolog.io.align import SpilledStream

    rng = np.random.default_rng(seed)
    tr = np.cumsum(rng.uniform(0.01, 0.04, 80)) + 100.0
    ts = np.sort(rng.uniform(tr[0] - 0.5, tr[-1] + rng.uniform(-1.5, 0.5), n))
    if kind == "repeated" and n > 3:
        ts[n // 2] = ts[n // 2 - 1]
    if kind == "backwards" and n > 8:
        ts[n // 2:n // 2 + 4] -= 1.0
    vs = rng.normal(0.0, 1.0, n)
    vs[rng.random(n) < 0.05] = np.nan
    vs[rng.random(n) < 0.05] = rng.choice([-9.0, 7.0, 9.0])

    def read(lo, hi):
        return ts[lo:hi].copy(), vs[lo:hi].copy()

    def table(spilled):
        issues = []
        s = SpilledStream("pa1", n, read, -5.0, 5.0, "p") if spilled else Stream("pa1", ts, vs, -5.0, 5.0, "p")
        frame, _ = assemble({"q1": Stream("q1", tr, np.zeros_like(tr))}, "q1", 0.1, ns=False,
                            issues=issues, lazy=[(["pa1"], lambda: {"pa1": s})])
        return frame.to_numpy().tobytes(), issues

    want = table(False)
    align.CLOCK_BLOCK, saved = block, align.CLOCK_BLOCK
    try:
        got = table(True)
    finally:
        align.CLOCK_BLOCK = saved
    assert got == want


@settings(max_examples=80, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 120), st.sampled_from([1, 2, 7]),
       st.sampled_from(["jitter", "ties", "wide", "ns", "zero"]))
def test_median_spacing_is_numpys_median_of_the_spacings(seed, n, block, kind):
    from hydrolog.io import align
    from hydrolog.io.align import median_spacing

    rng = np.random.default_rng(seed)
    steps = {"jitter": lambda: rng.uniform(0.02, 0.03, n), "ties": lambda: rng.integers(1, 4, n) * 0.025,
             "wide": lambda: np.exp(rng.uniform(-40, 40, n)), "ns": lambda: rng.integers(1, 10**8, n),
             "zero": lambda: rng.integers(0, 3, n) * 0.025}[kind]()
    t = np.cumsum(steps) + (1_700_000_000 * 10**9 if kind == "ns" else 0)
    scale = 1e9 if kind == "ns" else 1.0
    want = float(np.median(np.diff(t).astype(float) / scale))
    align.CLOCK_BLOCK, saved = block, align.CLOCK_BLOCK
    try:
        got = median_spacing(t, scale)
    finally:
        align.CLOCK_BLOCK = saved
    assert got == want
