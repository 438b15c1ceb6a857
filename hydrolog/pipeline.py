"""The pipeline: a log (or a trace) in, estimated, replayed and summarised; what ``report``,
``batch`` and ``compare`` call (docs/layers.md).

It sits above estimation, replay and the controllers, and below everything that presents
results: :func:`summarize_path` reads one input, runs the estimator over it
(:func:`hydrolog.estimation.estimate_log`), replays its controller where the log has a
reference (:func:`hydrolog.replay.replay_log`, for ``ucmd1..n``), and takes the figures from
:mod:`hydrolog.metrics`; a trace that estimate or replay wrote is taken as it is.
:func:`summarize_inputs` does that for every log among files, folders and glob patterns.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np
import pandas as pd

from hydrolog.control.base import controller_for
from hydrolog.errors import ConfigError, LogReadError
from hydrolog.estimation import estimate_log
from hydrolog.io import read_log
from hydrolog.io.inputs import expand_inputs
from hydrolog.metrics.segments import estimate_summary
from hydrolog.metrics.summary import BASE_KEYS, Comparison, RunSummary, compare_rows, make_summary
from hydrolog.metrics.tracking import log_tracking
from hydrolog.replay import replay_log
from hydrolog.rig import load_rig
from hydrolog.trace import block_columns


# ------------------------------------------------------------------ one run: log or trace -> summary


def is_trace(log) -> bool:
    """A trace is a Log that estimate/replay wrote (``meta.extra["kind"] == "trace"``)."""
    return (log.meta.extra or {}).get("kind") == "trace"


def _replay_controller(log, controller: str | None) -> str:
    return controller_for(log.meta.extra, controller)


def analyze_log(log, rig, controller: str | None = None):
    """Estimate and replay a log (or take a trace as it is).

    Returns
    -------
    trace : Log with the trace columns (m_hat, m_lo, m_hi, theta_*, excitation, ucmd* when
        replayed); estimate : the ``estimate --json`` mapping (with ``events``)
    """
    if is_trace(log):
        return log, trace_estimate(log)
    res = estimate_log(log, rig)
    trace = res.to_trace()
    estimate = dict(res.stats)
    trace = _with_replay(trace, log, rig, _replay_controller(log, controller))
    return trace, estimate


def _with_replay(trace, log, rig, controller: str):
    """Add ``ucmd1..n`` (what ``controller`` would have commanded) when the log has qref."""
    n = log.n_joints
    if not log.has(*[f"qref{i}" for i in range(1, n + 1)]):
        return trace
    rep = replay_log(log, rig, controller=controller)
    rf = rep.trace.frame
    cols = [c for c in block_columns("ucmd", n) if c in rf.columns]
    frame = trace.frame.copy()
    for c in cols:
        frame[c] = rf[c].to_numpy()
    extra = dict(trace.meta.extra)  # "controller" stays the one that recorded the log
    extra["replay"] = {"controller": controller, "command": rep.stats.get("command")}
    return type(trace)(frame, trace.meta).with_meta(extra=extra)


def trace_estimate(trace) -> dict[str, Any]:
    """The ``estimate --json`` mapping of a trace: as stored in its metadata, else recomputed
    from its columns with :func:`hydrolog.metrics.segments.estimate_summary`."""
    extra = trace.meta.extra or {}
    events = list(extra.get("events") or [])
    stored = extra.get("estimation")
    if isinstance(stored, Mapping) and "segments" in stored:
        return {**stored, "events": events}
    f = trace.frame
    if "m_hat" not in f.columns:
        return {}
    col = lambda c: f[c].to_numpy(float) if c in f.columns else None  # noqa: E731
    est = dict(estimate_summary(col("t"), col("m_hat"), col("m_lo"), col("m_hi"), col("m_true"), events))
    est["events"] = events
    if "excitation" in f.columns and est.get("excitation") is None:
        est["excitation"] = float(f["excitation"].to_numpy(float)[-1])
    return est


def tracking_tables(trace, rig) -> tuple[pd.DataFrame, dict[str, float]]:
    """Per-joint (joint, max_error_deg, rmse_deg, iae_deg_s) and Cartesian {max_error_cm,
    rmse_cm} figures from :mod:`hydrolog.metrics.tracking` (docs/design.md definitions)."""
    n = trace.n_joints
    if n == 0 or not trace.has(*[f"qref{i}" for i in range(1, n + 1)]):
        return pd.DataFrame(), {}
    res = log_tracking(trace, rig)
    return res.per_joint(), res.cartesian()


def summarize_trace(trace, rig, name: str, source: str = "", kind: str = "log",
                    estimate: Mapping | None = None) -> RunSummary:
    """The :class:`RunSummary` of a trace (tracking from its q/qref, estimation figures from
    ``estimate`` or the trace itself)."""
    est = dict(estimate) if estimate is not None else trace_estimate(trace)
    tracking, cart = tracking_tables(trace, rig)
    f = trace.frame
    extra = {"duration_s": trace.duration, "n_samples": len(trace)}
    n = trace.n_joints
    u = [f"u{i}" for i in range(1, n + 1)]
    uc = [f"ucmd{i}" for i in range(1, n + 1)]
    if n and trace.has(*u, *uc):
        d = np.abs(f[uc].to_numpy(float) - f[u].to_numpy(float))
        extra["ucmd_max_diff_v"] = float(np.nanmax(d)) if np.any(np.isfinite(d)) else None
    return make_summary(name, source, kind, estimate=est, tracking=tracking, cartesian=cart, extra=extra)


def run_name(path) -> str:
    return Path(path).stem


def summarize_path(path, rig="lab4dof", controller: str | None = None, channel_map=None,
                   want_trace: bool = True):
    """Read one log or trace, estimate and replay it, and summarise it.

    Returns
    -------
    (RunSummary, trace or None)
    """
    rig_obj = resolve_rig(rig)
    log = read_log(path, channel_map)
    kind = "trace" if is_trace(log) else "log"
    trace, est = analyze_log(log, rig_obj, controller)
    summ = summarize_trace(trace, rig_obj, run_name(path), str(path), kind, estimate=est)
    return summ, (trace if want_trace else None)


def resolve_rig(rig):
    """The rig file of a path or recipe name (:func:`hydrolog.rig.load_rig`); a Rig as it is."""
    return load_rig(rig) if isinstance(rig, (str, bytes)) or hasattr(rig, "__fspath__") else rig


def summarize_inputs(inputs: Iterable, rig="lab4dof", controller: str | None = None, channel_map=None):
    """Summarise every log among ``inputs`` (files, folders, glob patterns:
    :func:`hydrolog.io.inputs.expand_inputs`), in order.

    Returns
    -------
    runs : list of (RunSummary, trace); skipped : list of (path, reason) of inputs that are no log
    """
    skipped: list = []
    paths = expand_inputs(inputs, skipped=skipped)
    rig_obj = resolve_rig(rig)
    runs = [summarize_path(p, rig_obj, controller=controller, channel_map=channel_map) for p in paths]
    return runs, skipped


# ------------------------------------------------------------------ two inputs compared


def read_summary_file(path) -> list[dict[str, Any]]:
    """Rows of a ``summary.json`` (``report``'s or ``batch``'s), or of a single row object.

    Raises
    ------
    LogReadError
        Not JSON, or no summary rows in it.
    """
    p = Path(path)
    try:
        data = json.loads(p.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise LogReadError(f"{p}: not a readable summary: {err}") from err
    if isinstance(data, Mapping) and isinstance(data.get("rows"), list):
        rows = data["rows"]
    elif isinstance(data, Mapping) and isinstance(data.get("row"), Mapping):
        rows = [data["row"]]
    elif isinstance(data, Mapping) and any(k in data for k in BASE_KEYS):
        rows = [data]
    else:
        raise LogReadError(f"{p}: no summary rows in it (expected a hydrolog report or batch summary.json)")
    if not rows or not all(isinstance(r, Mapping) for r in rows):
        raise LogReadError(f"{p}: no summary rows in it")
    return [dict(r) for r in rows]


def load_rows(path, rig="lab4dof", controller=None, channel_map=None) -> list[dict[str, Any]]:
    """Summary rows of an input: a summary.json as it is, a log or trace summarised now."""
    if Path(path).suffix.lower() == ".json" and not Path(path).name.endswith(".meta.json"):
        return read_summary_file(path)
    summ, _ = summarize_path(path, rig, controller=controller, channel_map=channel_map, want_trace=False)
    return [summ.row()]


def compare_inputs(a, b, rig="lab4dof", controller=None, channel_map=None) -> list[Comparison]:
    """Compare two runs (logs, traces or summaries).  Multi-row summaries (batch) are paired
    by run name; a single row on each side is compared whatever the names.

    Raises
    ------
    ConfigError
        Two multi-row summaries with no run name in common.
    """
    ra = load_rows(a, rig, controller, channel_map)
    rb = load_rows(b, rig, controller, channel_map)
    if len(ra) == 1 and len(rb) == 1:
        na = str(ra[0].get("name") or a)
        nb = str(rb[0].get("name") or b)
        if na == nb:
            na, nb = f"{na} ({a})", f"{nb} ({b})"
        return [compare_rows(ra[0], rb[0], na, nb)]
    by_b = {str(r.get("name")): r for r in rb}
    pairs = [(r, by_b[str(r.get("name"))]) for r in ra if str(r.get("name")) in by_b]
    if not pairs:
        raise ConfigError(f"{a} and {b}: no run name in common to compare")
    return [compare_rows(x, y, f"{x.get('name')} (A)", f"{y.get('name')} (B)") for x, y in pairs]

