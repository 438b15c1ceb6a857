"""Tracking figures (docs/design.md): per joint max |e|, RMSE, IAE in deg; load point in cm."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from hydrolog.model.kinematics import load_point
from hydrolog.metrics.tracking import error_figures, tracking_figures


def test_sine_error_gives_textbook_figures(rig):
    # e = A sin(2 pi t) over whole periods: max A, RMSE A/sqrt2, IAE 2A/pi per second
    t = np.linspace(0.0, 4.0, 40001)
    A = np.radians([0.1, 0.2, 0.3, 0.4])
    qref = np.tile([0.0, 0.5, -0.8, 0.1], (len(t), 1))
    q = qref + np.sin(2 * np.pi * t)[:, None] * A
    r = tracking_figures(t, q, qref, rig.arm.geom)
    tab = r.per_joint()
    np.testing.assert_allclose(tab.max_error_deg, np.degrees(A), rtol=1e-6)
    np.testing.assert_allclose(tab.rmse_deg, np.degrees(A) / np.sqrt(2), rtol=1e-4)
    np.testing.assert_allclose(tab.iae_deg_s, np.degrees(A) * 2 / np.pi * 4.0, rtol=1e-4)
    # 95 % of |sin| lies below sin(0.95 pi/2)
    np.testing.assert_allclose(tab.p95_deg, np.degrees(A) * np.sin(0.95 * np.pi / 2), rtol=1e-3)
    assert r.stats["max_error_deg"] == pytest.approx(np.degrees(A).max())


def test_cartesian_error_of_a_slew_is_the_chord(rig):
    # joint 1 off by delta: the load point moves on a circle of radius r, |e| = 2 r sin(delta/2)
    t = np.arange(0.0, 1.0, 0.025)
    qref = np.tile([0.0, 0.3, -0.6, 0.2], (len(t), 1))
    delta = np.radians(0.5)
    q = qref.copy()
    q[:, 0] += delta
    p = load_point(rig.arm.geom, qref[0])
    radius = np.hypot(p[0], p[1])
    r = tracking_figures(t, q, qref, rig.arm.geom)
    np.testing.assert_allclose(r.stats["cart_max_error_cm"], 100 * 2 * radius * np.sin(delta / 2), rtol=1e-9)
    np.testing.assert_allclose(r.stats["cart_max_error_cm_z"], 0.0, atol=1e-12)
    frame = r.to_frame()
    assert list(frame.signal) == ["j1", "j2", "j3", "j4", "load_x", "load_y", "load_z", "load_norm"]
    np.testing.assert_allclose(frame.loc[0, "max"], 0.5, rtol=1e-12)


def test_dropouts_are_left_out(rig):
    t = np.arange(0.0, 2.0, 0.025)
    qref = np.zeros((len(t), 4)) + [0.0, 0.4, -0.7, 0.0]
    q = qref + np.radians(0.1)
    q[10:20] = np.nan
    q[30, 2] = qref[30, 2] + 1.0  # one huge error that must count
    r = tracking_figures(t, q, qref, rig.arm.geom)
    assert r.stats["max_error_deg_j3"] == pytest.approx(np.degrees(1.0))
    np.testing.assert_allclose(r.stats["max_error_deg_j1"], 0.1, rtol=1e-9)
    assert np.isfinite(r.stats["cart_max_error_cm"])
    assert np.isnan(r.e_cart[15]).all()


@settings(max_examples=40, deadline=None)
@given(arrays(float, (30, 2), elements=st.floats(-1.0, 1.0)))
def test_figures_ordered_and_sign_free(e):
    t = np.arange(30) * 0.025
    f = error_figures(t, e)
    g = error_figures(t, -e)
    for k in f:
        np.testing.assert_allclose(f[k], g[k])
    assert np.all(f["max"] >= f["rmse"] - 1e-15)
    assert np.all(f["max"] >= f["p95"] - 1e-15)
    assert np.all(f["iae"] <= f["max"] * (t[-1] - t[0]) + 1e-12)
