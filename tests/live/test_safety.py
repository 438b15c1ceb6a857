"""Command saturation and rate limit; range checks against the rig's limits and sensor full scale."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hydrolog.live.config import SafetyConfig
from hydrolog.live.safety import Limits, Safety, limit_command, range_violation
from hydrolog.step import Sample

vec = st.lists(st.floats(-50, 50), min_size=4, max_size=4).map(np.array)


@settings(max_examples=200, deadline=None)
@given(u=vec, prev=st.lists(st.floats(-10, 10), min_size=4, max_size=4).map(np.array),
       du=st.floats(0.01, 20))
def test_limited_command_respects_saturation_and_rate(u, prev, du):
    u_max = np.full(4, 10.0)
    out = limit_command(u, prev, u_max, du)
    assert np.all(np.abs(out) <= u_max + 1e-12)
    assert np.all(np.abs(out - prev) <= du + 1e-12)
    free = (np.abs(u) <= u_max) & (np.abs(u - prev) <= du)
    np.testing.assert_array_equal(out[free], u[free])  # untouched when within both limits


def test_non_finite_command_becomes_zero_volt():
    out = limit_command(np.array([np.nan, np.inf, -np.inf, 1.0]), np.zeros(4), np.full(4, 10.0), 100.0)
    np.testing.assert_array_equal(out, [0.0, 0.0, 0.0, 1.0])


def test_safety_class_matches_the_plain_function(rig):
    cfg = SafetyConfig(rate_limit=200.0)
    safety = Safety(rig, cfg)
    lim = Limits.from_rig(rig, cfg)
    assert lim.du_max == pytest.approx(200.0 * rig.sample_time)
    rng = np.random.default_rng(3)
    prev = np.zeros(4)
    for _ in range(50):
        u = rng.uniform(-15, 15, 4)
        expect = limit_command(u, prev, lim.u_max, lim.du_max)
        np.testing.assert_array_equal(safety.limit(u), expect)
        prev = expect


def _sample(rig, **kw):
    q = np.array([(j.q_min + j.q_max) / 2 for j in rig.joints])
    base = dict(t=0.0, q=q, pa=np.full(4, 3e6), pb=np.full(4, 2e6), qref=q.copy(), ps=8e6)
    base.update(kw)
    return Sample(**base)


def test_in_range_sample_passes(rig):
    assert Safety(rig, SafetyConfig()).check(_sample(rig)) is None


def test_angle_beyond_the_joint_limit_and_margin_names_the_joint(rig):
    s = Safety(rig, SafetyConfig(angle_margin=0.05))
    q = _sample(rig).q.copy()
    q[2] = rig.joints[2].q_max + 0.049
    assert s.check(_sample(rig, q=q)) is None  # inside the margin: a sensor may overshoot a little
    q[2] = rig.joints[2].q_max + 0.051
    assert "q3 (j3)" in s.check(_sample(rig, q=q))


def test_pressure_at_sensor_full_scale_or_negative_stops(rig):
    s = Safety(rig, SafetyConfig(pressure_margin=0.01))
    fs = rig.sensors.pressure_max
    pb = np.full(4, 2e6)
    pb[1] = 0.995 * fs
    assert "pressure pb2" in s.check(_sample(rig, pb=pb))
    pa = np.full(4, 3e6)
    pa[0] = -0.02 * fs
    assert "pressure pa1" in s.check(_sample(rig, pa=pa))
    assert "supply pressure" in s.check(_sample(rig, ps=fs))


def test_dropout_is_named_as_no_value(rig):
    q = _sample(rig).q.copy()
    q[3] = np.nan
    assert range_violation(_sample(rig, q=q), Limits.from_rig(rig, SafetyConfig())).startswith("q4 has no value")
