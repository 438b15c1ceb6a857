"""Plots: each function draws what its title says, on the ax it is given, with units on the axes."""

import io

import matplotlib.image as mpimg
import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

from hydrolog.io import Log, LogMeta
from hydrolog.model.kinematics import load_point
from hydrolog.report import plots


def synthetic_trace(rig, duration=6.0, dt=0.025, change_at=3.0, seed=0):
    """A trace as estimate/replay make it: a smooth motion, a load change, an estimate that settles."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, dt)
    n = len(t)
    qref = np.stack([0.3 * np.sin(0.5 * t + k) for k in range(4)], 1)
    q = qref + 0.002 * np.sin(3 * t)[:, None] + 1e-4 * rng.standard_normal((n, 4))
    m_true = np.where(t < change_at, 0.0, 2.5)
    m_hat = m_true + np.where(t < change_at, 0.3, 1.0) * np.exp(-(t - np.where(t < change_at, 0, change_at)) / 0.5)
    cols = {"t": t}
    for i in range(4):
        cols[f"q{i+1}"] = q[:, i]
        cols[f"pa{i+1}"] = 50e5 + 10e5 * np.sin(t + i)
        cols[f"pb{i+1}"] = 40e5 + 5e5 * np.cos(t + i)
        cols[f"u{i+1}"] = np.sin(2 * t + i)
        cols[f"qref{i+1}"] = qref[:, i]
        cols[f"ucmd{i+1}"] = np.sin(2 * t + i) + 0.01
    cols.update(ps=np.full(n, 160e5), m_true=m_true, m_hat=m_hat, m_lo=m_hat - 0.2, m_hi=m_hat + 0.2)
    for k, name in enumerate(rig.arm.param_names):
        cols[f"theta_{name}"] = m_hat if name == "m_t" else np.full(n, 1.0 + k)
    cols["excitation"] = np.clip(t / duration, 0, 1)
    events = [{"t": change_at + 0.2, "kind": "load_change"}]
    return Log(pd.DataFrame(cols), LogMeta(source="synthetic", extra={"kind": "trace", "events": events}))


@pytest.fixture(scope="module")
def trace(rig):
    return synthetic_trace(rig)


def _ax():
    return Figure().subplots()


def test_joint_error_plots_q_minus_qref_in_degrees(trace):
    f = trace.frame
    ax = plots.plot_joint_error(_ax(), f["t"], f["q2"], f["qref2"], 2)
    y = ax.lines[0].get_ydata()
    np.testing.assert_allclose(y, np.rad2deg(f["q2"] - f["qref2"]), rtol=1e-12)
    assert ax.get_title() == "Joint 2 tracking error"
    assert "[deg]" in ax.get_ylabel() and "[s]" in ax.get_xlabel()


def test_joint_error_of_several_runs_on_one_ax_has_a_legend(trace):
    f = trace.frame
    ax = _ax()
    for k, lab in enumerate(("C1", "C2")):
        plots.plot_joint_error(ax, f["t"], f["q1"] + 0.01 * k, f["qref1"], 1, label=lab, color=f"C{k}")
    runs = [ln for ln in ax.lines if ln.get_label() in ("C1", "C2")]
    assert [ln.get_label() for ln in runs] == ["C1", "C2"] and runs[0].get_color() != runs[1].get_color()
    np.testing.assert_allclose(runs[1].get_ydata() - runs[0].get_ydata(), np.rad2deg(0.01), rtol=1e-9)
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["C1", "C2"]


def test_estimate_error_plot_is_estimate_minus_truth_with_the_settling_band():
    m, est = np.array([0.0, 2.5, 5.0, 7.5]), np.array([0.05, 2.45, 5.2, 7.4])
    ax = plots.plot_estimate_error(_ax(), m, est, label="calibrated")
    ax = plots.plot_estimate_error(ax, m, est + 0.1, label="nominal", marker="s", color="C1")
    pts = [ln for ln in ax.lines if ln.get_label() in ("calibrated", "nominal")]
    np.testing.assert_allclose(pts[0].get_xdata(), m)
    np.testing.assert_allclose(pts[0].get_ydata(), est - m, atol=1e-12)
    np.testing.assert_allclose(pts[1].get_ydata(), est + 0.1 - m, atol=1e-12)
    bands = [c for c in ax.collections if c.get_label() == "settled band"]
    assert len(bands) == 1  # drawn once however many groups
    ys = bands[0].get_paths()[0].vertices[:, 1]
    np.testing.assert_allclose([ys.max(), ys.min()], [0.05 * 7.75, -0.05 * 7.75], rtol=1e-9)
    assert "[kg]" in ax.get_ylabel() and "[kg]" in ax.get_xlabel()


def test_load_point_error_is_the_cartesian_difference_in_cm(trace, rig):
    f = trace.frame
    q, qref = f[[f"q{i}" for i in range(1, 5)]].to_numpy(), f[[f"qref{i}" for i in range(1, 5)]].to_numpy()
    p, pr = load_point(rig.arm.geom, q), load_point(rig.arm.geom, qref)
    ax = plots.plot_load_point_error(_ax(), f["t"], p, pr)
    assert [ln.get_label() for ln in ax.lines[:3]] == ["e_x", "e_y", "e_z"]
    for k in range(3):
        np.testing.assert_allclose(ax.lines[k].get_ydata(), 100 * (p[:, k] - pr[:, k]), rtol=1e-12)
    assert "[cm]" in ax.get_ylabel()


def test_payload_plot_marks_events_band_truth_and_transitions(trace):
    f = trace.frame
    ax = plots.plot_payload(_ax(), f["t"], f["m_hat"], f["m_lo"], f["m_hi"], f["m_true"],
                            events=[3.2, 5.0], transitions=[(3.0, 4.0)])
    labels = [ln.get_label() for ln in ax.lines]
    assert "estimate m_hat" in labels and "true mass" in labels
    assert sum(1 for ln in ax.lines if ln.get_linestyle() == ":") == 2  # one line per event
    np.testing.assert_allclose(ax.lines[0].get_ydata(), f["m_hat"])
    assert len(ax.patches) == 1  # the shaded transition
    assert len(ax.collections) == 1  # the 95 % band
    assert "[kg]" in ax.get_ylabel()


def test_payload_plot_without_truth_draws_no_truth_line(trace):
    f = trace.frame
    ax = plots.plot_payload(_ax(), f["t"], f["m_hat"], m_true=np.full(len(f), np.nan))
    assert [ln.get_label() for ln in ax.lines] == ["estimate m_hat"]


def test_parameter_figure_draws_every_theta_column_grouped_by_unit(trace, rig):
    fig = plots.figure_parameters(trace)
    axes = [a for a in fig.axes if a.get_visible()]
    assert len(axes) == 4
    drawn = sorted(ln.get_label() for a in axes for ln in a.lines)
    assert drawn == sorted(rig.arm.param_names)
    units = {a.get_ylabel() for a in axes}
    assert units == {"estimate [kg]", "estimate [N m]", "estimate [N m s/rad]"}


def test_excitation_plot_shades_where_below_threshold(trace):
    f = trace.frame
    ax = plots.plot_excitation(_ax(), f["t"], f["excitation"], threshold=0.5)
    np.testing.assert_allclose(ax.lines[0].get_ydata(), f["excitation"])
    assert len(ax.collections) == 1
    ax2 = plots.plot_excitation(_ax(), f["t"], f["excitation"] + 1.0, threshold=0.5)
    assert len(ax2.collections) == 0  # never below: nothing shaded


def test_pressures_in_bar_and_valve_commands_in_volt(trace):
    f = trace.frame
    ax = plots.plot_pressures(_ax(), f["t"], f["pa1"], f["pb1"], 1, f["ps"])
    np.testing.assert_allclose(ax.lines[0].get_ydata(), f["pa1"] * 1e-5)
    assert "[bar]" in ax.get_ylabel()
    ax = plots.plot_valve_command(_ax(), f["t"], f["u3"], f["ucmd3"], 3)
    np.testing.assert_allclose(ax.lines[1].get_ydata(), f["ucmd3"])
    assert ax.get_title() == "Joint 3 valve command" and "[V]" in ax.get_ylabel()


def test_trace_figures_build_every_figure_and_pngs_decode(trace, rig):
    figs = plots.trace_figures(trace, rig, transitions=[(3.0, 3.6)])
    assert set(figs) == {"joint_errors", "load_point_error", "payload", "parameters",
                         "pressures", "valve_commands", "excitation"}
    for name, fig in figs.items():
        png = plots.figure_png(fig)
        assert png[:8] == b"\x89PNG\r\n\x1a\n"
        img = mpimg.imread(io.BytesIO(png), format="png")
        assert img.shape[0] > 100 and img.shape[1] > 100
        assert np.std(img[..., :3]) > 0.01, f"{name} is blank"


def test_trace_figures_skip_what_the_trace_lacks(trace):
    f = trace.frame.drop(columns=[c for c in trace.frame.columns if c.startswith(("qref", "theta_", "u"))]
                         + ["excitation"])
    figs = plots.trace_figures(Log(f, trace.meta))
    assert set(figs) == {"payload", "pressures"}


def test_transitions_run_to_convergence_and_unsettled_segments_are_apart():
    segs = [{"t_start_s": 0.0, "t_end_s": 10.0, "convergence_s": 2.0},
            {"t_start_s": 10.0, "t_end_s": 20.0, "convergence_s": 3.5},
            {"t_start_s": 20.0, "t_end_s": 30.0, "convergence_s": None}]
    assert plots.transitions_from_segments(segs) == [(10.0, 13.5)]
    assert plots.unsettled_from_segments(segs) == [(20.0, 30.0)]


def test_payload_plot_hatches_unsettled_segments(trace):
    f = trace.frame
    ax = plots.plot_payload(_ax(), f["t"], f["m_hat"], unsettled=[(1.0, 2.0), (4.0, 5.0)])
    assert len(ax.patches) == 2 and all(p.get_hatch() == "//" for p in ax.patches)
    assert "never settled" in [h.get_label() for h in ax.get_legend().legend_handles]
