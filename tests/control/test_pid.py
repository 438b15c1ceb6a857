"""PID (C1): the plain step against the controller object, gains, anti-windup, dropouts."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hydrolog.control import make_controller
from hydrolog.control.pid import (PAPER_GAINS, PIDController, PIDGains, initial_state, load_pid_gains,
                                  make_pid, pid_step, reference_velocity_of)
from hydrolog.errors import ConfigError
from hydrolog.step import Sample

U_MAX = np.full(4, 10.0)


def _samples(n=200, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.025
    qref = np.stack([0.3 * np.sin(0.7 * t + k) for k in range(4)], 1)
    q = qref + 0.01 * rng.normal(size=qref.shape)
    return t, q, qref


def test_controller_equals_the_plain_step(rig):
    g = load_pid_gains()
    ctrl = PIDController(g, U_MAX)
    st_ = initial_state()
    for t, q, qr in zip(*_samples()):
        u_ref, st_, _ = pid_step(g, U_MAX, st_, t, q, qr)
        u = ctrl.step(Sample(t, q, np.zeros(4), np.zeros(4), qr))
        np.testing.assert_array_equal(u, u_ref)


def test_reset_forgets_everything(rig):
    ctrl = make_pid(rig)
    t, q, qr = _samples(50)
    first = [ctrl.step(Sample(a, b, None, None, c)) for a, b, c in zip(t, q, qr)]
    ctrl.reset()
    again = [ctrl.step(Sample(a, b, None, None, c)) for a, b, c in zip(t, q, qr)]
    np.testing.assert_array_equal(first, again)


def test_proportional_part_and_saturation():
    g = PIDGains(kp=(10.0, 20.0, 30.0, 40.0), ki=(0.0,) * 4, kd=(0.0,) * 4)
    e = np.array([0.1, -0.1, 0.2, 1.0])
    u, _, diag = pid_step(g, U_MAX, initial_state(), 0.0, np.zeros(4), e)
    np.testing.assert_allclose(u, [1.0, -2.0, 6.0, 10.0])  # kp e, the last one saturated at 10 V
    assert list(diag["saturated"]) == [False, False, False, True]


def test_anti_windup_freezes_the_integral_while_saturated():
    g = PIDGains(kp=(100.0,) * 4, ki=(10.0,) * 4, kd=(0.0,) * 4, i_max=(50.0,) * 4)
    st_ = initial_state()
    for k in range(400):  # 10 s with a 0.5 rad error: kp e = 50 V, far beyond 10 V
        u, st_, _ = pid_step(g, U_MAX, st_, k * 0.025, np.zeros(4), np.full(4, 0.5))
    np.testing.assert_allclose(u, 10.0)
    assert np.all(np.abs(st_.integral) <= 0.025 + 1e-12)  # integrated only at the first sample
    # the error reverses: the command leaves saturation at once
    u, st_, _ = pid_step(g, U_MAX, st_, 400 * 0.025, np.zeros(4), np.full(4, -0.01))
    assert np.all(u < 0)


def test_integral_clamp():
    g = PIDGains(kp=(0.0,) * 4, ki=(1.0,) * 4, kd=(0.0,) * 4, i_max=(2.0,) * 4)
    st_ = initial_state()
    for k in range(2000):
        u, st_, _ = pid_step(g, U_MAX, st_, k * 0.025, np.zeros(4), np.full(4, 0.5))
    np.testing.assert_allclose(u, 2.0)


def test_dropout_sample_holds_the_command_and_state():
    g = load_pid_gains()
    st_ = initial_state()
    t, q, qr = _samples(20)
    for k in range(10):
        u, st_, _ = pid_step(g, U_MAX, st_, t[k], q[k], qr[k])
    u_nan, st_nan, diag = pid_step(g, U_MAX, st_, t[10], np.full(4, np.nan), qr[10])
    np.testing.assert_array_equal(u_nan, u)
    assert st_nan is st_ and diag["held"]


@settings(max_examples=50, deadline=None)
@given(c=st.lists(st.floats(-5, 5), min_size=3, max_size=3),
       h=st.lists(st.floats(0.005, 0.05), min_size=2, max_size=2))
def test_reference_velocity_is_exact_for_quadratics(c, h):
    t0, t1 = 1.0, 1.0 + h[0]
    t = t1 + h[1]
    f = lambda x: c[0] + c[1] * x + c[2] * x**2  # noqa: E731
    v = reference_velocity_of(t, np.array([f(t)]), t1, np.array([f(t1)]), t0, np.array([f(t0)]), 2)
    np.testing.assert_allclose(v, [c[1] + 2 * c[2] * t], rtol=1e-9, atol=1e-9)


def test_feed_forward_uses_the_reference_velocity():
    g = PIDGains(kp=(0.0,) * 4, ki=(0.0,) * 4, kd=(0.0,) * 4, kff=(2.0,) * 4)
    st_ = initial_state()
    for k in range(4):  # qref = 0.1 t: 0.1 rad/s
        u, st_, _ = pid_step(g, U_MAX, st_, k * 0.025, np.full(4, 0.1 * k * 0.025), np.full(4, 0.1 * k * 0.025))
    np.testing.assert_allclose(u, 0.2)


def test_gain_sets(rig):
    paper = load_pid_gains(table="paper")
    assert paper.kp == PAPER_GAINS.kp == (10.0, 14.0, 44.0, 6.0)
    assert paper.ki == (2.0, 2.5, 1.5, 4.0) and paper.kd == (0.5, 0.3, 0.5, 1.0)
    retuned = load_pid_gains()
    assert retuned.kp != paper.kp and any(k > 0 for k in retuned.kff)
    ctrl = make_controller("pid", rig)
    assert ctrl.gains == retuned and ctrl.name == "pid"
    assert make_controller("pid", rig, gains="paper").gains == PAPER_GAINS
    assert make_controller("pid", rig, kp=[1, 2, 3, 4]).gains.kp == (1.0, 2.0, 3.0, 4.0)


def test_bad_gain_files_name_the_key(tmp_path, rig):
    p = tmp_path / "pid.toml"
    p.write_text("[retuned]\nkp = [1, 2, 3]\nki = [0, 0, 0, 0]\nkd = [0, 0, 0, 0]\n")
    with pytest.raises(ConfigError, match="'kp' must be a list of 4 numbers"):
        load_pid_gains(p)
    p.write_text("[retuned]\nkp = [1, 2, 3, 4]\nki = [0, 0, 0, 0]\nkd = [0, 0, 0, 0]\nkx = 1\n")
    with pytest.raises(ConfigError, match="unknown key 'kx'"):
        load_pid_gains(p)
    with pytest.raises(ConfigError, match=r"no table \[fast\]"):
        load_pid_gains(p, table="fast")
    with pytest.raises(ConfigError, match="unknown option 'kq'"):
        make_pid(rig, kq=[1, 2, 3, 4])
