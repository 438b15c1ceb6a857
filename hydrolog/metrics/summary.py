"""A run's summary row, the comparison of two summaries, and the ``--fail-if`` expressions.

Pure figures from figures: :mod:`hydrolog.pipeline` estimates and replays a log and hands the
outcome to :func:`make_summary`; ``batch``, ``compare`` and ``report`` read the rows.

A *summary row* is a flat mapping of one run's headline figures (docs/design.md "Figures, defined
once"), the same keys for every run so that ``batch`` can put rows in one table and ``compare``
can subtract them:

=====================  ====  ==========================================================
key                    unit  meaning
=====================  ====  ==========================================================
mass_kg                kg    final payload estimate
ci95_lo_kg, ci95_hi_kg kg    its 95 % interval
converged_at_s         s     when the estimate converged (``estimate --json``), None: never
true_mass_kg           kg    true payload of the last segment, where the log has ``m_true``
error_pct              %     signed error % (estimate - truth) of the segment whose final
                             estimate is worst (the ``error_pct`` of ``estimate --json`` segments)
abs_error_pct          %     its absolute value: the worst |error %| (settled or not)
error_avg_pct          %     signed error % of the worst segment's settled average (Table 3 "Avg.")
abs_error_avg_pct      %     its absolute value
verdict                -     the estimate's verdict: ok, doubtful or unusable (docs/verdicts.md)
n_warnings             -     how many warnings it carries
convergence_s          s     worst segment convergence time (None: a segment never settled);
                             against truth where the log has it, else against the segment's
                             final estimate (:mod:`hydrolog.metrics.segments`)
n_segments, unsettled_segments, n_events
excitation             -     the estimator's excitation figure
max_error_deg          deg   worst joint's max |q - qref|; also ``max_error_deg_j<i>``
rmse_deg               deg   worst joint's RMSE; also ``rmse_deg_j<i>``
iae_deg_s              deg s worst joint's IAE; also ``iae_deg_s_j<i>``
p95_deg                deg   worst joint's 95th percentile of |e|; also ``p95_deg_j<i>``
cart_max_error_cm      cm    max load-point distance error; ``cart_rmse_cm``, ``cart_p95_cm``
ucmd_max_diff_v        V     max |ucmd - u| over joints (replay against the record)
duration_s, n_samples  s, -  length of the log
=====================  ====  ==========================================================

Timing figures (samples per second) are left out of the row on purpose: the same log must give
the same row on any machine, in any process (``batch -j 2`` and ``--dask`` give identical rows).

``--fail-if`` expressions: ``KEY OP VALUE`` with OP one of ``> >= < <=``.  An unsigned VALUE
(``error_pct>5``) tests the figure itself (in ``compare``: the figure of run B); a signed VALUE
(``error_pct>+1``, ``rmse_deg<-0.1``) tests the change B - A in ``compare``; a signed VALUE with
``%`` (``rmse_deg>+10%``) tests the relative change (B - A) / |A| in percent.  A text figure
is tested with ``==`` or ``!=``: ``verdict!=ok`` (in ``compare``: the verdict of run B).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
import pandas as pd

from hydrolog.errors import ConfigError

#: keys every summary row has (per-joint keys are added for each joint found)
BASE_KEYS = ("mass_kg", "ci95_lo_kg", "ci95_hi_kg", "converged_at_s", "true_mass_kg", "error_pct",
             "abs_error_pct", "error_avg_pct", "abs_error_avg_pct", "verdict", "n_warnings", "convergence_s", "n_segments", "unsettled_segments", "n_events", "excitation",
             "max_error_deg", "rmse_deg", "iae_deg_s", "p95_deg", "cart_max_error_cm", "cart_rmse_cm",
             "cart_p95_cm", "ucmd_max_diff_v", "duration_s", "n_samples")
PER_JOINT_KEYS = ("max_error_deg", "rmse_deg", "iae_deg_s", "p95_deg")
#: keys for which a missing value (None) means "never": compared as +infinity
NEVER_KEYS = ("converged_at_s", "convergence_s")
#: text columns of a row (not figures)
LABEL_KEYS = ("name", "source", "kind", "error", "verdict")


def known_keys(n_joints: int = 4) -> tuple[str, ...]:
    """Every figure a summary row can hold (for validating ``--fail-if`` keys)."""
    per = tuple(f"{k}_j{i}" for k in PER_JOINT_KEYS for i in range(1, n_joints + 1))
    return BASE_KEYS + per


def _num(v) -> float | None:
    if v is None:
        return None
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


# ------------------------------------------------------------------ the summary row


@dataclass(frozen=True)
class RunSummary:
    """One run's figures.

    name : run label (file stem); source : input path; kind : "log", "trace" or "summary"
    stats : flat mapping of :data:`BASE_KEYS` and per-joint keys (None where not known)
    tracking : per-joint table (joint, max_error_deg, rmse_deg, iae_deg_s), may be empty
    segments : per-segment table in Table 3's form, may be empty
    estimate : the ``estimate --json`` object (when the run was estimated), else {}
    """

    name: str
    source: str = ""
    kind: str = "log"
    stats: Mapping[str, Any] = field(default_factory=dict)
    tracking: pd.DataFrame = field(default_factory=pd.DataFrame)
    cartesian: pd.DataFrame = field(default_factory=pd.DataFrame)
    segments: pd.DataFrame = field(default_factory=pd.DataFrame)
    estimate: Mapping[str, Any] = field(default_factory=dict)

    def row(self) -> dict[str, Any]:
        """The flat summary row: name, source, kind, then every figure."""
        return {"name": self.name, "source": self.source, "kind": self.kind, **dict(self.stats)}

    def to_frame(self) -> pd.DataFrame:
        """One-row DataFrame of :meth:`row`."""
        return pd.DataFrame([self.row()])

    def to_dict(self) -> dict[str, Any]:
        """Everything, for ``summary.json``."""
        return {"row": self.row(), "tracking": self.tracking, "cartesian": self.cartesian,
                "segments": self.segments, "estimate": dict(self.estimate)}


def tracking_stats(tracking: pd.DataFrame) -> dict[str, float | None]:
    """Per-joint and worst-joint tracking figures from a per-joint table.

    Parameters
    ----------
    tracking : DataFrame with columns ``joint`` (1-based), ``max_error_deg``, ``rmse_deg``,
        ``iae_deg_s`` (docs/design.md: e = q - qref; max |e|, RMSE, IAE = trapezoid integral of |e|)
    """
    out: dict[str, float | None] = {}
    if tracking is None or len(tracking) == 0:
        return {k: None for k in PER_JOINT_KEYS}
    for k in PER_JOINT_KEYS:
        if k not in tracking.columns:
            out[k] = None
            continue
        vals = tracking[k].to_numpy(float)
        for j, v in zip(tracking["joint"].to_numpy(int), vals):
            out[f"{k}_j{j}"] = _num(v)
        out[k] = _num(np.nanmax(vals)) if np.any(np.isfinite(vals)) else None
    return out


def estimate_stats(est: Mapping[str, Any]) -> dict[str, float | None]:
    """Summary figures from an ``estimate --json`` object (docs/design.md keys)."""
    if not est:
        return {k: None for k in ("mass_kg", "ci95_lo_kg", "ci95_hi_kg", "converged_at_s", "true_mass_kg",
                                  "error_pct", "abs_error_pct", "error_avg_pct", "abs_error_avg_pct", "verdict",
                                  "n_warnings", "convergence_s", "n_segments", "unsettled_segments",
                                  "n_events", "excitation")}
    ci = est.get("ci95_kg") or [None, None]
    segs = list(est.get("segments") or [])
    truth = [s for s in segs if _num(s.get("true_mass_kg")) is not None]
    errs = [e for e in (_num(s.get("error_pct")) for s in truth) if e is not None]
    avg_errs = [e for e in (_num((s.get("settled_stats") or {}).get("error_avg_pct")) for s in truth)
                if e is not None]
    worst = max(errs, key=abs) if errs else None  # signed, the largest in size
    worst_avg = max(avg_errs, key=abs) if avg_errs else None
    conv = [_num(s.get("convergence_s")) for s in (truth or segs)]
    unsettled = sum(1 for s in segs if _num(s.get("convergence_s")) is None)
    exc = est.get("excitation")
    if isinstance(exc, Mapping):  # the estimator may give a mapping; take its headline value
        exc = exc.get("value", exc.get("payload", exc.get("min")))
    return {
        "mass_kg": _num(est.get("mass_kg")),
        "ci95_lo_kg": _num(ci[0]), "ci95_hi_kg": _num(ci[1]),
        "converged_at_s": _num(est.get("converged_at_s")),
        "true_mass_kg": _num(truth[-1].get("true_mass_kg")) if truth else None,
        # a segment without a settled average has no error %: it counts in unsettled_segments
        "error_pct": worst,
        "abs_error_pct": None if worst is None else abs(worst),
        "error_avg_pct": worst_avg,
        "abs_error_avg_pct": None if worst_avg is None else abs(worst_avg),
        "verdict": est.get("verdict"),
        "n_warnings": len(est.get("warnings") or []) if "verdict" in est else None,
        "convergence_s": (None if (not conv or any(c is None for c in conv)) else max(conv)),
        "n_segments": len(segs),
        "unsettled_segments": unsettled,
        "n_events": len(est.get("events") or []),
        "excitation": _num(exc),
    }


def make_summary(name: str, source: str = "", kind: str = "log", estimate: Mapping | None = None,
                 tracking: pd.DataFrame | None = None, cartesian: Mapping | None = None,
                 extra: Mapping | None = None, segments: pd.DataFrame | None = None) -> RunSummary:
    """Assemble a :class:`RunSummary` from the estimate object and the tracking tables.

    Parameters
    ----------
    estimate : ``estimate --json`` object, or None
    tracking : per-joint table (see :func:`tracking_stats`), or None
    cartesian : {"max_error_cm": ..., "rmse_cm": ...} of the load point, or None
    extra : more figures (duration_s, n_samples, ucmd_max_diff_v, ...)
    segments : Table 3 form table (defaults to the estimate's segments)
    """
    tracking = tracking if tracking is not None else pd.DataFrame()
    stats: dict[str, Any] = {k: None for k in BASE_KEYS}
    stats.update(estimate_stats(estimate or {}))
    stats.update(tracking_stats(tracking))
    cart = dict(cartesian or {})
    stats["cart_max_error_cm"] = _num(cart.get("max_error_cm"))
    stats["cart_rmse_cm"] = _num(cart.get("rmse_cm"))
    stats["cart_p95_cm"] = _num(cart.get("p95_cm"))
    stats.update({k: v for k, v in (extra or {}).items()})
    if segments is None:
        segments = pd.DataFrame(list((estimate or {}).get("segments") or []))
    cart_frame = pd.DataFrame([cart]) if cart else pd.DataFrame()
    return RunSummary(name, str(source), kind, stats, tracking, cart_frame, segments, dict(estimate or {}))


# ------------------------------------------------------------------ comparison of two summaries


@dataclass(frozen=True)
class Comparison:
    """Figures of two runs side by side with their change (B - A), as evo_res does.

    name_a, name_b : the runs' labels
    frame : DataFrame (figure, a, b, delta, delta_pct), one row per figure either run has;
        delta_pct = 100 (b - a) / |a| (None where a is 0 or missing)
    """

    name_a: str
    name_b: str
    frame: pd.DataFrame

    def to_frame(self) -> pd.DataFrame:
        return self.frame.copy()

    def value(self, key: str, which: str) -> float | None:
        hit = self.frame.loc[self.frame["figure"] == key, which]
        return _num(hit.iloc[0]) if len(hit) else None

    def to_dict(self) -> dict[str, Any]:
        return {"a": self.name_a, "b": self.name_b,
                "figures": {r["figure"]: {k: r[k] for k in ("a", "b", "delta", "delta_pct")}
                            for r in self.frame.to_dict(orient="records")}}


def compare_rows(a: Mapping[str, Any], b: Mapping[str, Any], name_a: str = "A", name_b: str = "B") -> Comparison:
    """Compare two summary rows figure by figure (keys of either; labels skipped)."""
    keys = [k for k in a if k not in LABEL_KEYS] + [k for k in b if k not in LABEL_KEYS and k not in a]
    rows = []
    for k in keys:
        va, vb = _num(a.get(k)), _num(b.get(k))
        if va is None and vb is None and (a.get(k) is not None or b.get(k) is not None):
            continue  # text values
        d = vb - va if va is not None and vb is not None else None
        dp = 100.0 * d / abs(va) if d is not None and va not in (None, 0.0) else None
        rows.append({"figure": k, "a": va, "b": vb, "delta": d, "delta_pct": dp})
    return Comparison(name_a, name_b, pd.DataFrame(rows, columns=["figure", "a", "b", "delta", "delta_pct"]))


# ------------------------------------------------------------------ --fail-if


_OPS = {">": lambda x, y: x > y, ">=": lambda x, y: x >= y, "<": lambda x, y: x < y, "<=": lambda x, y: x <= y}
_EXPR = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(>=|<=|>|<)\s*([+-])?\s*"
                   r"((?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?)\s*(%)?\s*$")
_TEXT_EXPR = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_]*)\s*(==|!=)\s*([A-Za-z_]+)\s*$")
#: text figures a --fail-if can test with == or !=, and their values
TEXT_KEYS = {"verdict": ("ok", "doubtful", "unusable")}


@dataclass(frozen=True)
class FailIf:
    """A parsed ``--fail-if`` threshold.

    key : figure name; op : comparison; value : threshold (signed for a delta)
    delta : True when the threshold is on the change B - A (signed VALUE)
    relative : True when the change is in percent of |A| (``+10%``)
    text : the expression as the user wrote it
    """

    key: str
    op: str
    value: float | str
    delta: bool = False
    relative: bool = False
    text: str = ""

    def test(self, x) -> bool:
        if self.op in ("==", "!="):
            return (x == self.value) is (self.op == "==")
        return bool(_OPS[self.op](x, self.value))


@dataclass(frozen=True)
class Trigger:
    """One threshold's outcome on one run.  ``observed`` None: the figure is missing."""

    expr: FailIf
    run: str
    observed: float | None
    triggered: bool
    detail: str

    def to_dict(self) -> dict[str, Any]:
        return {"expr": self.expr.text, "run": self.run, "observed": self.observed,
                "triggered": self.triggered, "detail": self.detail}


def parse_fail_if(text: str, keys: Iterable[str] | None = None) -> FailIf:
    """Parse ``KEY OP VALUE`` (see the module docstring).

    Raises
    ------
    ConfigError
        Not of that form, or KEY is not among ``keys`` (when given; the message lists them).
    """
    mt = _TEXT_EXPR.match(text or "")
    if mt:
        key, op, word = mt.groups()
        if key not in TEXT_KEYS or word not in TEXT_KEYS[key]:
            known = "; ".join(f"{k}: {', '.join(v)}" for k, v in TEXT_KEYS.items())
            raise ConfigError(f"--fail-if '{text}': == and != test a text figure ({known})")
        return FailIf(key, op, word, text=text.strip())
    m = _EXPR.match(text or "")
    if not m:
        raise ConfigError(f"--fail-if '{text}': expected KEY OP VALUE such as 'error_pct>5', "
                          f"'max_error_deg>0.7' or, in compare, 'error_pct>+1' (OP: > >= < <=)")
    key, op, sign, num, pct = m.groups()
    if pct and not sign:
        raise ConfigError(f"--fail-if '{text}': a percentage is a relative change: write a signed value "
                          f"such as '{key}{op}+{num}%'")
    if keys is not None and key not in set(keys):
        raise ConfigError(f"--fail-if '{text}': unknown figure '{key}'; known: {', '.join(keys)}")
    value = float(num) * (-1.0 if sign == "-" else 1.0)
    return FailIf(key, op, value, delta=sign is not None, relative=pct is not None, text=text.strip())


def _observed(row: Mapping[str, Any], key: str) -> float | str | None:
    if key in TEXT_KEYS:
        v = row.get(key)
        return v if isinstance(v, str) else None
    v = _num(row.get(key))
    if v is None and key in NEVER_KEYS and _num(row.get("n_segments")):
        return math.inf  # estimated, but never converged
    return v


def check_row(exprs: Sequence[FailIf], row: Mapping[str, Any], run: str | None = None) -> list[Trigger]:
    """Absolute thresholds on one summary row (``batch``).  Delta thresholds raise ConfigError."""
    run = run if run is not None else str(row.get("name", ""))
    out = []
    for e in exprs:
        if e.delta:
            raise ConfigError(f"--fail-if '{e.text}': a signed threshold is a change between two runs; "
                              f"use it with 'hydrolog compare'")
        x = _observed(row, e.key)
        if x is None:
            out.append(Trigger(e, run, None, False, f"{e.text}: {e.key} not available for {run}"))
            continue
        hit = e.test(x)
        out.append(Trigger(e, run, x, hit, f"{e.text}: {e.key} = {_fmt(x)} for {run}"
                                              + (" (triggered)" if hit else "")))
    return out


def check_comparison(exprs: Sequence[FailIf], comp: Comparison) -> list[Trigger]:
    """Thresholds on a comparison: signed ones on the change, unsigned ones on run B."""
    out = []
    run = f"{comp.name_a} -> {comp.name_b}"
    for e in exprs:
        if e.key in TEXT_KEYS:
            raise ConfigError(f"--fail-if '{e.text}': {e.key} is a text figure; test it on each run with "
                              f"'hydrolog batch --fail-if'")
        a, b = comp.value(e.key, "a"), comp.value(e.key, "b")
        if e.key in NEVER_KEYS:  # estimated but never converged: +infinity
            a = math.inf if a is None and comp.value("n_segments", "a") else a
            b = math.inf if b is None and comp.value("n_segments", "b") else b
        if not e.delta:
            x = b
            what = f"{e.key} = {_fmt(b)} in {comp.name_b}"
        elif a is None or b is None:
            x, what = None, f"{e.key} missing in {comp.name_a if a is None else comp.name_b}"
        elif math.isinf(a) or math.isinf(b):
            x = 0.0 if a == b else (math.inf if b > a else -math.inf)
            what = f"{e.key} {_fmt(a)} -> {_fmt(b)}"
        elif e.relative:
            x = 100.0 * (b - a) / abs(a) if a != 0 else (math.inf if b != a else 0.0)
            what = f"{e.key} {_fmt(a)} -> {_fmt(b)}: change {x:+.4g} %"
        else:
            x = b - a
            what = f"{e.key} {_fmt(a)} -> {_fmt(b)}: change {x:+.4g}"
        if x is None:
            out.append(Trigger(e, run, None, False, f"{e.text}: {what}"))
            continue
        hit = e.test(x)
        out.append(Trigger(e, run, x, hit, f"{e.text}: {what}" + (" (triggered)" if hit else "")))
    return out


def _fmt(x) -> str:
    if x is None:
        return "n/a"
    if isinstance(x, str):
        return x
    if math.isinf(x):
        return "never" if x > 0 else "-inf"
    return f"{x:.4g}"
