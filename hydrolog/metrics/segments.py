"""Estimation figures per constant-load segment, as docs/design.md "Figures, defined once" has them.

Convergence time: the first time after the segment's start from which
``|m_hat - m| <= max(5 % of m, 0.1 kg)`` holds to the segment's end.  Over the settled part
(convergence to end): average, max, min, RMSE and SD of m_hat, and the error % of the
average, the max and the min (paper Table 3).  Every ``error_*pct`` key is signed (estimate
minus truth); its absolute value is the same key with ``abs_`` in front.  A segment that never settles is reported as
such (``settled: false``), never dropped.

Segments are the stretches between changes of ``m_true`` when the log has it (reporting
against truth), else between the estimator's load-change events; without truth the
reference mass of a segment is its final estimate (convergence is then self-consistency).
"""

from __future__ import annotations

import numpy as np


def tolerance(m: float) -> float:
    """max(5 % of m, 0.1 kg), kg."""
    return max(0.05 * abs(m), 0.1)


def segment_bounds(t, m_true=None, events=()):
    """Index ranges [(i0, i1), ...] of the constant-load segments (i1 exclusive).

    t : (N,) s; m_true : (N,) kg or None; events : dicts with "t" (used without m_true).
    """
    N = len(t)
    cuts = [0]
    if m_true is not None and np.any(np.isfinite(m_true)):
        m = np.asarray(m_true, float)
        # carry the last known truth over NaN rows
        idx = np.where(np.isfinite(m), np.arange(N), 0)
        np.maximum.accumulate(idx, out=idx)
        mf = m[idx]
        ch = np.nonzero(np.abs(np.diff(mf)) > 1e-9)[0] + 1
        cuts += [int(c) for c in ch]
    else:
        for ev in events or ():
            k = int(np.searchsorted(t, float(ev["t"])))
            if 0 < k < N and k > cuts[-1]:
                cuts.append(k)
    cuts.append(N)
    return [(a, b) for a, b in zip(cuts[:-1], cuts[1:]) if b > a]


def convergence_index(m_hat, m: float):
    """First index from which |m_hat - m| <= tolerance(m) holds to the end, or None."""
    ok = np.abs(np.asarray(m_hat, float) - m) <= tolerance(m)
    ok &= np.isfinite(m_hat)
    if len(ok) == 0 or not ok[-1]:
        return None
    bad = np.nonzero(~ok)[0]
    return 0 if len(bad) == 0 else int(bad[-1] + 1)


def covered(m_lo, m_hi, m: float, tol: float = 0.0):
    """Whether the 95 % interval holds the reference ``m`` (kg) at each sample, shape (N,) bool:
    ``m_lo - tol <= m <= m_hi + tol`` (``tol``, kg, for reading back rounded intervals)."""
    return (np.asarray(m_lo) <= m + tol) & (m - tol <= np.asarray(m_hi))


def settled_stats(m_hat, m: float, m_lo=None, m_hi=None) -> dict:
    """Table 3 figures of the settled samples ``m_hat`` (kg) against the reference ``m``."""
    x = np.asarray(m_hat, float)
    avg, mx, mn = float(x.mean()), float(x.max()), float(x.min())
    pct = (lambda v: (v - m) / m * 100.0) if m > 0 else (lambda v: None)  # signed
    d = {"n": int(len(x)), "avg_kg": avg, "max_kg": mx, "min_kg": mn,
         "rmse_kg": float(np.sqrt(np.mean((x - m) ** 2))), "sd_kg": float(x.std()),
         "error_avg_pct": pct(avg), "error_max_pct": pct(mx), "error_min_pct": pct(mn),
         "abs_error_avg_pct": None if pct(avg) is None else abs(pct(avg))}
    if m_lo is not None:
        d["coverage"] = float(np.mean(covered(m_lo, m_hi, m)))
    return d


def segment_figures(t, m_hat, m_lo, m_hi, m_true=None, events=()) -> list[dict]:
    """One dict per constant-load segment (the ``segments`` list of ``estimate --json``)."""
    t = np.asarray(t, float)
    out = []
    truth = m_true is not None and np.any(np.isfinite(m_true))
    for i0, i1 in segment_bounds(t, m_true if truth else None, events):
        seg = {"t_start_s": float(t[i0]), "t_end_s": float(t[i1 - 1]),
               "mass_kg": float(m_hat[i1 - 1]), "ci95_kg": [float(m_lo[i1 - 1]), float(m_hi[i1 - 1])]}
        if truth:
            mt = np.asarray(m_true[i0:i1], float)
            m = float(np.nanmedian(mt))
            seg["true_mass_kg"] = m
            seg["error_pct"] = (seg["mass_kg"] - m) / m * 100.0 if m > 0 else None  # signed
            seg["abs_error_pct"] = None if seg["error_pct"] is None else abs(seg["error_pct"])
            seg["error_kg"] = seg["mass_kg"] - m
            seg["convergence_basis"] = "m_true"
        else:
            m = seg["mass_kg"]
            seg["convergence_basis"] = "final estimate"
        k = convergence_index(m_hat[i0:i1], m)
        seg["settled"] = k is not None
        seg["convergence_s"] = None if k is None else float(t[i0 + k] - t[i0])
        seg["settled_stats"] = (settled_stats(m_hat[i0 + k:i1], m, m_lo[i0 + k:i1], m_hi[i0 + k:i1])
                                if k is not None else None)
        out.append(seg)
    return out


def estimate_summary(t, m_hat, m_lo, m_hi, m_true=None, events=()) -> dict:
    """The figure keys of ``estimate --json`` (mass_kg, ci95_kg, converged_at_s, segments)."""
    segs = segment_figures(t, m_hat, m_lo, m_hi, m_true, events)
    last = segs[-1]
    conv = None if last["convergence_s"] is None else last["t_start_s"] + last["convergence_s"]
    return {"mass_kg": float(m_hat[-1]), "ci95_kg": [float(m_lo[-1]), float(m_hi[-1])],
            "converged_at_s": conv, "segments": segs}
