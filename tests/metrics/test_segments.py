"""docs/design.md estimation figures per constant-load segment."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hydrolog.metrics.segments import (convergence_index, estimate_summary, segment_bounds,
                                      segment_figures, settled_stats, tolerance)


def test_tolerance_is_5_percent_or_0p1_kg():
    assert tolerance(0.0) == 0.1 and tolerance(1.0) == 0.1 and tolerance(5.0) == pytest.approx(0.25)


def test_convergence_is_the_last_entry_into_the_band():
    m_hat = np.array([0, 4, 5.0, 5.5, 5.1, 4.9, 5.0])
    assert convergence_index(m_hat, 5.0) == 4  # 5.5 leaves the 0.25 kg band at index 3
    assert convergence_index(np.array([5.0, 5.0, 6.0]), 5.0) is None


@given(st.lists(st.floats(0, 10), min_size=1, max_size=60), st.floats(0, 10))
@settings(max_examples=80, deadline=None)
def test_convergence_index_invariant(xs, m):
    x = np.array(xs)
    k = convergence_index(x, m)
    ok = np.abs(x - m) <= tolerance(m)
    if k is None:
        assert not ok[-1]
    else:
        assert ok[k:].all() and (k == 0 or not ok[k - 1])


def test_table3_figures_of_the_settled_part():
    x = np.array([4.8, 5.0, 5.2, 5.1])
    d = settled_stats(x, 5.0, x - 0.15, x + 0.15)
    assert d["avg_kg"] == pytest.approx(5.025) and d["max_kg"] == 5.2 and d["min_kg"] == 4.8
    assert d["error_avg_pct"] == pytest.approx(0.5) and d["error_max_pct"] == pytest.approx(4.0)
    assert d["error_min_pct"] == pytest.approx(-4.0)  # signed: estimate minus truth
    assert d["abs_error_avg_pct"] == pytest.approx(0.5)
    assert d["rmse_kg"] == pytest.approx(np.sqrt(np.mean((x - 5.0) ** 2)))
    assert d["sd_kg"] == pytest.approx(x.std())
    assert d["coverage"] == pytest.approx(0.5)  # 4.8 and 5.2 miss 5.0 by more than 0.15
    assert settled_stats(np.array([0.05]), 0.0)["error_avg_pct"] is None


def test_segments_follow_m_true_and_report_a_segment_that_never_settles():
    t = np.arange(40) * 0.5
    m_true = np.where(t < 10, 0.0, 5.0)
    m_hat = np.where(t < 10, 0.02, 3.0)
    m_hat[-5:] = 4.0  # never within 0.25 kg of 5
    segs = segment_figures(t, m_hat, m_hat - 0.1, m_hat + 0.1, m_true)
    assert [(s["t_start_s"], s["t_end_s"]) for s in segs] == [(0.0, 9.5), (10.0, 19.5)]
    assert segs[0]["settled"] and segs[0]["convergence_s"] == 0.0 and segs[0]["error_pct"] is None
    assert not segs[1]["settled"] and segs[1]["convergence_s"] is None and segs[1]["settled_stats"] is None
    assert segs[1]["error_pct"] == pytest.approx((4.0 - 5.0) / 5.0 * 100)


def test_without_truth_segments_come_from_events():
    t = np.arange(100) * 0.1
    bounds = segment_bounds(t, None, [{"t": 3.0, "kind": "load_change"}, {"t": 7.05, "kind": "load_change"}])
    assert bounds == [(0, 30), (30, 71), (71, 100)]
    m = np.ones(100)
    s = estimate_summary(t, m, m - 0.1, m + 0.1, None, [{"t": 3.0}])
    assert len(s["segments"]) == 2 and s["segments"][1]["convergence_basis"] == "final estimate"
    assert s["converged_at_s"] == pytest.approx(3.0)
