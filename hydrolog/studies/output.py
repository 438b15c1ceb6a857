"""What the study modules share: recipe values, table cells, figures, and writing the results.

Every study writes through the report code (:func:`hydrolog.report.render.write_report`):
``<kind>.md``, a self-contained ``<kind>.html`` (images inline), ``<kind>.json`` and one PNG per
figure, each file written atomically.  The figure builders here make a
:class:`matplotlib.figure.Figure` (no pyplot state, safe in worker processes) and draw with
the plot functions of :mod:`hydrolog.report.plots`.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from hydrolog.errors import ConfigError
from hydrolog.report.plots import (plot_estimate_error, plot_joint_error, plot_payload,
                                   transitions_from_segments, unsettled_from_segments)
from hydrolog.report.render import Table, write_report

# ---------------------------------------------------------------- recipe values


def recipe_value(recipe: Mapping, key: str, default=None, kind=None, zero_ok: bool = False):
    """``recipe[key]`` (or ``default``), checked against ``kind``; None stays None.

    Parameters
    ----------
    recipe : the study recipe's table (``_source`` names its file in the messages)
    kind : ``"num_list"``, ``"int_list"``, ``"str_list"`` (non-empty arrays), ``int``, ``str``,
        ``float`` (a positive number; with ``zero_ok`` a finite number >= 0) or None (as it is)

    Raises
    ------
    ConfigError
        naming the file and the key.
    """
    v = recipe.get(key, default)
    src = recipe.get("_source", "study recipe")
    if v is None:
        return None
    if kind == "num_list":
        if not isinstance(v, list) or not v or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in v):
            raise ConfigError(f"{src}: '{key}' must be a non-empty array of numbers")
        return [float(x) for x in v]
    if kind == "int_list":
        if not isinstance(v, list) or not v or any(isinstance(x, bool) or not isinstance(x, int) for x in v):
            raise ConfigError(f"{src}: '{key}' must be a non-empty array of integers")
        return list(v)
    if kind == "str_list":
        if not isinstance(v, list) or not v or any(not isinstance(x, str) for x in v):
            raise ConfigError(f"{src}: '{key}' must be a non-empty array of names")
        return list(v)
    if kind is int and (isinstance(v, bool) or not isinstance(v, int)):
        raise ConfigError(f"{src}: '{key}' must be an integer, got {v!r}")
    if kind is float:
        number = not isinstance(v, bool) and isinstance(v, (int, float))
        if zero_ok and (not number or v < 0 or not math.isfinite(v)):
            raise ConfigError(f"{src}: '{key}' must be a number >= 0, got {v!r}")
        if not zero_ok and (not number or not v > 0):
            raise ConfigError(f"{src}: '{key}' must be a positive number, got {v!r}")
        return float(v)
    if kind is str and not isinstance(v, str):
        raise ConfigError(f"{src}: '{key}' must be a string, got {v!r}")
    return v


# ---------------------------------------------------------------- tables


def fmt(v, spec: str = ".3f", missing: str = "-") -> str:
    """A number formatted with ``spec``; None, NaN and inf as ``missing``."""
    return missing if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


def table(caption: str, headers: Sequence[str], rows: Sequence[Sequence[Any]], note: str = ""):
    """A :class:`hydrolog.report.render.Table` of already formatted ``rows`` under ``headers``."""
    import pandas as pd

    return Table(caption, pd.DataFrame([list(r) for r in rows], columns=list(headers)), note)


def write_study(out: Path, kind: str, title: str, sections: Sequence, data: Mapping,
                figures: Mapping | None = None, captions: Mapping[str, str] | None = None):
    """Write ``<kind>.md``, ``<kind>.html``, ``<kind>.json`` (``data``) and the figures' PNGs.

    Returns the :class:`hydrolog.report.render.ReportFiles`.
    """
    return write_report(out, title, sections, figures=figures, summary=data, captions=captions,
                        basename=kind, summary_name=f"{kind}.json")


# ---------------------------------------------------------------- series kept for the figures


def series(t, **columns) -> dict:
    """A run's time series as plain lists (they cross process boundaries and are dropped from
    the JSON): ``t`` shape (N,) s, each column shape (N,) or (N, k) in SI units."""
    out = {"t": np.asarray(t, float).tolist()}
    out.update({k: np.asarray(v, float).tolist() for k, v in columns.items() if v is not None})
    return out


# ---------------------------------------------------------------- figure builders


def figure_joint_errors_compare(runs: Mapping[str, Mapping], title: str):
    """Tracking error per joint of several runs on shared axes (one per joint).

    ``runs`` maps a legend label (C1, C2, ...) to :func:`series` with ``q`` and ``qref``
    (shape (N, 4), rad).
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 5.2), layout="constrained")
    axes = fig.subplots(2, 2, squeeze=False).ravel()
    for k, (label, s) in enumerate(runs.items()):
        t, q, qref = np.asarray(s["t"]), np.asarray(s["q"]), np.asarray(s["qref"])
        for j, ax in enumerate(axes):
            plot_joint_error(ax, t, q[:, j], qref[:, j], j + 1, label=label, color=f"C{k}")
    fig.suptitle(title)
    return fig


def figure_estimate_errors(groups: Mapping[str, tuple], title: str):
    """Estimate minus truth per run, one marker per group (rig file): ``groups`` maps a label
    to ``(m_true, m_est)`` arrays of shape (R,), kg."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 4.0), layout="constrained")
    ax = fig.subplots()
    for k, (label, (m, est)) in enumerate(groups.items()):
        plot_estimate_error(ax, m, est, label=label, marker="os^vD"[k % 5], color=f"C{k}")
    fig.suptitle(title)
    return fig


def figure_payload_runs(runs: Mapping[str, Mapping], title: str):
    """Payload estimate with its band, truth, events and transitions, one axis per run.

    ``runs`` maps a run's label to :func:`series` with ``m_hat``, ``m_lo``, ``m_hi``,
    ``m_true`` (kg) plus ``events`` (s) and ``segments`` (the ``estimate --json`` segments).
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 3.2 * max(1, len(runs)) + 0.4), layout="constrained")
    axes = fig.subplots(max(1, len(runs)), 1, squeeze=False).ravel()
    for ax, (label, s) in zip(axes, runs.items()):
        segs = s.get("segments") or []
        plot_payload(ax, s["t"], s["m_hat"], s.get("m_lo"), s.get("m_hi"), s.get("m_true"),
                     events=s.get("events") or (), transitions=transitions_from_segments(segs),
                     unsettled=unsettled_from_segments(segs))
        ax.set_title(f"Payload mass estimate: {label}")
    fig.suptitle(title)
    return fig
