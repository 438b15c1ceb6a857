"""Plots of a run (matplotlib, Agg): one function per plot, each drawing on an ``ax`` it is given.

The plot functions take plain arrays (SI units in, display units on the axes: deg, cm, bar,
V, kg) and never create a window or call ``plt.show()``.  The ``figure_*`` builders make a
:class:`matplotlib.figure.Figure` directly (no pyplot state, safe in worker processes) from a
trace (a :class:`hydrolog.io.Log` with the trace columns of the interfaces), call the plot
functions on its axes, and return it; :func:`trace_figures` builds every figure the trace's
columns allow, and :func:`figure_png` turns one into PNG bytes.

Paper figures: joint tracking error (Fig. 6 and 10), load-point error in x, y, z (Fig. 11),
payload estimate with its band, true mass, events and transition stretches (Fig. 8 and 12),
all parameter estimates (Fig. 7).
"""

from __future__ import annotations

import io
import re
from typing import Iterable, Mapping, Sequence

import numpy as np

import matplotlib

matplotlib.use("Agg", force=False)
from matplotlib.figure import Figure  # noqa: E402

from hydrolog.model.kinematics import load_point

RAD2DEG = 180.0 / np.pi
PA2BAR = 1e-5
M2CM = 100.0

#: parameter groups of arm.param_names: (prefix regex, label, unit)
PARAM_GROUPS = (
    (r"m_t|m_\d+", "masses (payload m_t and links m_i)", "kg"),
    (r"Fc_\d+", "Coulomb friction Fc_i", "N m"),
    (r"Fv_\d+", "viscous friction Fv_i", "N m s/rad"),
    (r"off_\d+", "torque offsets D1c_i", "N m"),
)


# ------------------------------------------------------------------ plot functions (one ax each)


def _decorate(ax, title: str, ylabel: str, legend: str | None = "small", ncol: int = 1,
              xlabel: str = "time [s]"):
    """Title, axis labels, a legend (font size ``legend``; None: no legend) and a light grid."""
    ax.set_title(title)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    if legend is not None:
        ax.legend(loc="upper right", fontsize=legend, ncol=ncol)
    ax.grid(True, lw=0.3)
    return ax


def plot_joint_error(ax, t, q, qref, joint: int, label: str | None = None, color: str = "C0"):
    """Tracking error e = q - qref of one joint in degrees (paper Fig. 6 and 10).

    Called once per run on the same ``ax`` with a ``label`` each (and a ``color``), it
    compares runs (e.g. C1 / C2 / C3) on one joint, with a legend.

    Parameters
    ----------
    ax : matplotlib Axes
    t : ndarray, shape (N,), s
    q, qref : ndarray, shape (N,), rad, measured and desired angle of the joint
    joint : int, 1-based joint number (for the title)
    label : legend entry of this run, or None (no legend)
    color : matplotlib colour of the line
    """
    e = (np.asarray(q, float) - np.asarray(qref, float)) * RAD2DEG  # eq. 10: Z1 = q - q_d
    ax.plot(t, e, lw=0.8, color=color, label=label)
    ax.axhline(0.0, color="0.6", lw=0.5)
    return _decorate(ax, f"Joint {joint} tracking error", "e = q - q_ref [deg]",
                     legend="x-small" if label is not None else None)


def plot_estimate_error(ax, m_true, m_est, label: str | None = None, marker: str = "o",
                        color: str = "C0", rel: float = 0.05, floor: float = 0.1):
    """Payload estimate minus the true mass per run, against the true mass (Table 3's runs).

    The shaded band is the settling rule of the Table 3 figures, |m_hat - m| <= max(rel m,
    floor) (docs/design.md); call once per group of runs (e.g. per rig file) with a ``label`` each.

    Parameters
    ----------
    ax : matplotlib Axes
    m_true : ndarray, shape (R,), kg, true payload of each run
    m_est : ndarray, shape (R,), kg, the run's estimate (e.g. the average of its settled part)
    label, marker, color : legend entry, marker and colour of these runs
    rel, floor : the band's relative half-width (-) and its floor, kg
    """
    m_true = np.asarray(m_true, float)
    err = np.asarray(m_est, float) - m_true
    ax.plot(m_true, err, ls="none", marker=marker, color=color, ms=5, alpha=0.8, label=label)
    grid = np.unique(np.concatenate([m_true, [0.0]])) if m_true.size else np.array([0.0, 1.0])
    grid = np.linspace(grid.min() - 0.25, grid.max() + 0.25, 50)
    half = np.maximum(rel * np.abs(grid), floor)
    band = [c for c in ax.collections if c.get_label() == "settled band"]
    if not band:
        ax.fill_between(grid, -half, half, color="0.88", lw=0, zorder=0, label="settled band")
    ax.axhline(0.0, color="0.5", lw=0.6)
    return _decorate(ax, "Payload estimate per run against the truth", "m_hat - m [kg]",
                     xlabel="true payload m [kg]")


def plot_load_point_error(ax, t, p, pref):
    """Load-point position error in x, y, z in centimetres (paper Fig. 11).

    Parameters
    ----------
    t : ndarray, shape (N,), s
    p, pref : ndarray, shape (N, 3), m, actual and desired world position of the load point
    """
    e = (np.asarray(p, float) - np.asarray(pref, float)) * M2CM
    for k, axis in enumerate("xyz"):
        ax.plot(t, e[:, k], lw=0.8, label=f"e_{axis}")
    ax.axhline(0.0, color="0.6", lw=0.5)
    return _decorate(ax, "Load-point tracking error (Cartesian)", "position error [cm]")


def plot_payload(ax, t, m_hat, m_lo=None, m_hi=None, m_true=None,
                 events: Iterable[float] = (), transitions: Iterable[tuple[float, float]] = (),
                 unsettled: Iterable[tuple[float, float]] = ()):
    """Payload estimate with its 95 % band, the true mass, events and transitions (Fig. 8, 12).

    Parameters
    ----------
    t : ndarray, shape (N,), s
    m_hat : ndarray, shape (N,), kg, estimated payload (theta_1 = m_t, eq. 6)
    m_lo, m_hi : ndarray, shape (N,), kg, bounds of the 95 % interval, or None
    m_true : ndarray, shape (N,), kg, true payload where known (NaN or None elsewhere)
    events : times of detected load changes, s (eq. 37-38: Gamma_1 reset), drawn as lines
    transitions : (t0, t1) stretches, s, from a load change until the estimate settles, shaded
    unsettled : (t0, t1) segments, s, where the estimate never settled, hatched
    """
    t = np.asarray(t, float)
    for k, (t0, t1) in enumerate(transitions):
        ax.axvspan(t0, t1, color="0.85", lw=0, label="transition" if k == 0 else None)
    for k, (t0, t1) in enumerate(unsettled):
        ax.axvspan(t0, t1, facecolor="none", edgecolor="C3", hatch="//", lw=0, alpha=0.35,
                   label="never settled" if k == 0 else None)
    if m_lo is not None and m_hi is not None:
        ax.fill_between(t, m_lo, m_hi, color="C0", alpha=0.25, lw=0, label="95 % interval")
    ax.plot(t, m_hat, color="C0", lw=1.0, label="estimate m_hat")
    if m_true is not None and np.any(np.isfinite(m_true)):
        ax.plot(t, m_true, color="k", lw=1.0, ls="--", label="true mass")
    for k, te in enumerate(events):
        ax.axvline(te, color="C3", lw=0.8, ls=":", label="load change detected" if k == 0 else None)
    # scale to the estimate and the truth: the band starts huge (no data yet) and would flatten all
    core = np.concatenate([np.asarray(m_hat, float).ravel(),
                           np.asarray(m_true, float).ravel() if m_true is not None else np.array([])])
    core = core[np.isfinite(core)]
    if core.size:
        lo, hi = float(core.min()), float(core.max())
        pad = max(0.15 * (hi - lo), 0.5)
        ax.set_ylim(lo - pad, hi + pad)
    return _decorate(ax, "Payload mass estimate", "payload [kg]")


def plot_parameters(ax, t, theta, names: Sequence[str], title: str, unit: str):
    """Estimates of a group of parameters over time (paper Fig. 7).

    Parameters
    ----------
    t : ndarray, shape (N,), s
    theta : ndarray, shape (N, k), the group's estimates in ``unit``
    names : k parameter names (arm.param_names entries)
    """
    theta = np.asarray(theta, float).reshape(len(t), -1)
    for k, name in enumerate(names):
        ax.plot(t, theta[:, k], lw=0.9, label=name)
    return _decorate(ax, f"Estimates: {title}", f"estimate [{unit}]", legend="x-small", ncol=min(len(names), 3))


def plot_pressures(ax, t, pa, pb, joint: int, ps=None):
    """Cap-side and rod-side chamber pressures of one actuator, in bar.

    Parameters
    ----------
    t : ndarray, shape (N,), s
    pa, pb : ndarray, shape (N,), Pa
    ps : ndarray, shape (N,), Pa, supply pressure, or None
    """
    ax.plot(t, np.asarray(pa, float) * PA2BAR, lw=0.8, label="p_a (cap side)")
    ax.plot(t, np.asarray(pb, float) * PA2BAR, lw=0.8, label="p_b (rod side)")
    if ps is not None:
        ax.plot(t, np.asarray(ps, float) * PA2BAR, lw=0.6, color="0.5", ls="--", label="p_s (supply)")
    return _decorate(ax, f"Joint {joint} chamber pressures", "pressure [bar]", legend="x-small")


def plot_valve_command(ax, t, u=None, ucmd=None, joint: int = 1):
    """Valve command of one joint: as recorded (u) and as the replayed controller commands (ucmd), V.

    Parameters
    ----------
    t : ndarray, shape (N,), s
    u, ucmd : ndarray, shape (N,), V, or None
    """
    if u is not None:
        ax.plot(t, u, lw=0.8, label="u recorded")
    if ucmd is not None:
        ax.plot(t, ucmd, lw=0.8, ls="--", label="u_cmd replayed")
    return _decorate(ax, f"Joint {joint} valve command", "valve voltage [V]", legend="x-small")


def plot_excitation(ax, t, excitation, threshold: float | None = None):
    """How well the data tells the payload, over time (the estimator's excitation measure).

    Parameters
    ----------
    t : ndarray, shape (N,), s
    excitation : ndarray, shape (N,), dimensionless (as the estimator defines it)
    threshold : level below which the payload is not identifiable, or None
    """
    ax.plot(t, excitation, lw=0.9, color="C2", label="excitation")
    if threshold is not None:
        ax.axhline(threshold, color="C3", ls="--", lw=0.8, label="poorly excited below")
        low = np.asarray(excitation, float) < threshold
        if np.any(low):
            ax.fill_between(t, 0, 1, where=low, transform=ax.get_xaxis_transform(),
                            color="C3", alpha=0.12, lw=0)
    return _decorate(ax, "Excitation of the payload parameter", "excitation [-]")


# ------------------------------------------------------------------ figure builders (trace -> Figure)


def _cols(frame, prefix: str) -> list[str]:
    return sorted((c for c in frame.columns if re.fullmatch(rf"{prefix}\d+", c)),
                  key=lambda c: int(c[len(prefix):]))


def _grid(n: int, title: str, height: float = 2.3):
    rows = int(np.ceil(n / 2)) if n > 1 else 1
    cols = 2 if n > 1 else 1
    fig = Figure(figsize=(10, height * rows + 0.6), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax in axes[n:]:
        ax.set_visible(False)
    fig.suptitle(title)
    return fig, axes[:n]


def figure_joint_errors(trace) -> Figure:
    """Tracking error of every joint (needs q and qref)."""
    f = trace.frame
    qc, rc = _cols(f, "q"), _cols(f, "qref")
    fig, axes = _grid(len(qc), "Joint tracking error (Fig. 6 / 10)")
    for i, ax in enumerate(axes):
        plot_joint_error(ax, f["t"].to_numpy(), f[qc[i]].to_numpy(), f[rc[i]].to_numpy(), i + 1)
    return fig


def figure_load_point_error(trace, rig) -> Figure:
    """Load-point error in x, y, z (needs q, qref and the rig's geometry)."""
    f = trace.frame
    q = f[_cols(f, "q")].to_numpy(float)
    qref = f[_cols(f, "qref")].to_numpy(float)
    geom = rig.arm.geom
    fig = Figure(figsize=(10, 3.6), layout="constrained")
    plot_load_point_error(fig.subplots(), f["t"].to_numpy(), load_point(geom, q), load_point(geom, qref))
    return fig


def figure_payload(trace, transitions: Iterable[tuple[float, float]] = (),
                   unsettled: Iterable[tuple[float, float]] = ()) -> Figure:
    """Payload estimate, band, true mass, detected events, shaded transitions."""
    f = trace.frame
    events = [float(e["t"]) for e in (trace.meta.extra.get("events") or [])
              if e.get("kind", "load_change") == "load_change" and "t" in e]
    fig = Figure(figsize=(10, 4.0), layout="constrained")
    plot_payload(fig.subplots(), f["t"].to_numpy(), f["m_hat"].to_numpy(),
                 f["m_lo"].to_numpy() if "m_lo" in f else None,
                 f["m_hi"].to_numpy() if "m_hi" in f else None,
                 f["m_true"].to_numpy() if "m_true" in f else None,
                 events=events, transitions=transitions, unsettled=unsettled)
    return fig


def figure_parameters(trace) -> Figure:
    """Every ``theta_<name>`` column, grouped by unit (Fig. 7)."""
    f = trace.frame
    names = [c[len("theta_"):] for c in f.columns if c.startswith("theta_")]
    groups = []
    for rx, label, unit in PARAM_GROUPS:
        members = [n for n in names if re.fullmatch(rx, n)]
        if members:
            groups.append((members, label, unit))
    rest = [n for n in names if not any(n in g[0] for g in groups)]
    if rest:
        groups.append((rest, "other parameters", "-"))
    fig, axes = _grid(len(groups), "Parameter estimates (Fig. 7)", height=2.8)
    t = f["t"].to_numpy()
    for ax, (members, label, unit) in zip(axes, groups):
        plot_parameters(ax, t, f[[f"theta_{n}" for n in members]].to_numpy(), members, label, unit)
    return fig


def figure_pressures(trace) -> Figure:
    f = trace.frame
    pa, pb = _cols(f, "pa"), _cols(f, "pb")
    ps = f["ps"].to_numpy() if "ps" in f else None
    fig, axes = _grid(len(pa), "Chamber pressures")
    for i, ax in enumerate(axes):
        plot_pressures(ax, f["t"].to_numpy(), f[pa[i]].to_numpy(), f[pb[i]].to_numpy(), i + 1, ps)
    return fig


def figure_valve_commands(trace) -> Figure:
    f = trace.frame
    u, uc = _cols(f, "u"), _cols(f, "ucmd")
    n = max(len(u), len(uc))
    fig, axes = _grid(n, "Valve commands")
    for i, ax in enumerate(axes):
        plot_valve_command(ax, f["t"].to_numpy(),
                           f[u[i]].to_numpy() if i < len(u) else None,
                           f[uc[i]].to_numpy() if i < len(uc) else None, i + 1)
    return fig


def figure_excitation(trace, threshold: float | None = None) -> Figure:
    f = trace.frame
    fig = Figure(figsize=(10, 3.0), layout="constrained")
    plot_excitation(fig.subplots(), f["t"].to_numpy(), f["excitation"].to_numpy(), threshold)
    return fig


def trace_figures(trace, rig=None, transitions: Iterable[tuple[float, float]] = (),
                  excitation_threshold: float | None = None,
                  unsettled: Iterable[tuple[float, float]] = ()) -> dict[str, Figure]:
    """Every figure that the trace's columns allow, by file stem (``joint_errors``, ``payload``, ...)."""
    f = trace.frame
    n = len(_cols(f, "q"))
    has = lambda *c: all(x in f.columns for x in c)  # noqa: E731
    out: dict[str, Figure] = {}
    if n and len(_cols(f, "qref")) == n:
        out["joint_errors"] = figure_joint_errors(trace)
        if rig is not None and n == 4:
            out["load_point_error"] = figure_load_point_error(trace, rig)
    if has("m_hat"):
        out["payload"] = figure_payload(trace, transitions, unsettled)
    if any(c.startswith("theta_") for c in f.columns):
        out["parameters"] = figure_parameters(trace)
    if _cols(f, "pa") and len(_cols(f, "pa")) == len(_cols(f, "pb")):
        out["pressures"] = figure_pressures(trace)
    if _cols(f, "u") or _cols(f, "ucmd"):
        out["valve_commands"] = figure_valve_commands(trace)
    if has("excitation"):
        out["excitation"] = figure_excitation(trace, excitation_threshold)
    return out


def figure_png(fig: Figure, dpi: int = 90) -> bytes:
    """PNG bytes of ``fig`` (no software tag, so that the bytes depend on the data only)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    return buf.getvalue()


def transitions_from_segments(segments: Sequence[Mapping]) -> list[tuple[float, float]]:
    """(t_start, t_start + convergence_s) of each segment after the first that settles.
    ``segments`` are the ``estimate --json`` segment objects (hydrolog.metrics.segments)."""
    out = []
    for k, s in enumerate(segments):
        conv = s.get("convergence_s")
        if k == 0 or conv is None:
            continue
        t0, t1 = float(s["t_start_s"]), float(s["t_end_s"])
        out.append((t0, min(t1, t0 + float(conv))))
    return out


def unsettled_from_segments(segments: Sequence[Mapping]) -> list[tuple[float, float]]:
    """(t_start, t_end) of each segment whose estimate never settled."""
    return [(float(s["t_start_s"]), float(s["t_end_s"])) for s in segments if s.get("convergence_s") is None]
