"""Eq. 31's filter, discretised exactly: it must match the continuous filter."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hydrolog.estimation.filters import (FirstOrderFilter, foh_coeffs, lowpass_array,
                                         lowpass_continuous_ramp, lowpass_continuous_sine,
                                         lowpass_step)


@given(sigma=st.floats(0.005, 2.0), h=st.floats(0.001, 0.2), slope=st.floats(-5, 5), x0=st.floats(-3, 3))
@settings(max_examples=60, deadline=None)
def test_discrete_filter_is_exact_on_a_ramp(sigma, h, slope, x0):
    t = np.arange(200) * h
    x = x0 + slope * t
    y = lowpass_array(x, sigma, h)
    np.testing.assert_allclose(y, lowpass_continuous_ramp(t, slope, sigma, x0), atol=1e-9 * (1 + abs(slope) * t[-1]))


def test_discrete_filter_tracks_a_sine_to_second_order():
    sigma, w = 0.05, 2 * np.pi * 1.0
    errs = []
    for h in (0.025, 0.0125):
        t = np.arange(int(4 / h) + 1) * h
        y = lowpass_array(np.sin(w * t), sigma, h, x0=0.0)
        errs.append(np.max(np.abs(y - lowpass_continuous_sine(t, w, sigma))))
    assert errs[0] < 0.01  # at the rig's 25 ms
    assert errs[0] / errs[1] > 3.5  # halving h divides the error by ~4: second order


def test_stateful_filter_equals_the_plain_step_and_lfilter():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(300, 3))
    f = FirstOrderFilter(0.07)
    out = [f.step(xi, 0.025) for xi in x]
    a, b0, b1 = foh_coeffs(0.07, 0.025)
    y = x[0].copy()
    ref = [y]
    for k in range(1, len(x)):
        y = lowpass_step(y, x[k - 1], x[k], a, b0, b1)
        ref.append(y)
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-14)
    np.testing.assert_allclose(out, lowpass_array(x, 0.07, 0.025), rtol=0, atol=1e-12)


def test_derivative_filter_gives_the_velocity_of_a_ramp():
    f = FirstOrderFilter(0.03)
    t = np.arange(400) * 0.025
    x = 0.4 * t
    for xi in x:
        f.step(xi, 0.025)
    assert f.derivative(x[-1]) == pytest.approx(0.4, rel=1e-9)


def test_filter_rejects_a_non_positive_time_constant():
    with pytest.raises(ValueError, match="sigma must be positive"):
        FirstOrderFilter(0.0)


def test_pieces_with_carried_state_give_lfilter_on_the_whole_signal():
    """lowpass_piece (compiled when numba imports) fed in pieces equals scipy's lfilter on the
    whole signal bit for bit: the log path filters a piece at a time."""
    from scipy.signal import lfilter

    from hydrolog.estimation.filters import lowpass_piece, rest_state

    rng = np.random.default_rng(1)
    x = rng.normal(size=(1000, 2, 3)) * 100
    c = foh_coeffs(0.05, 0.025)
    zi = rest_state(c, x[0])
    ref, zf = lfilter([c[2], c[1]], [1.0, -c[0]], x, axis=0, zi=zi)
    parts, z = [], zi
    for a, b in ((0, 1), (1, 400), (400, 1000)):
        y, z = lowpass_piece(x[a:b], c, z)
        parts.append(y)
    np.testing.assert_array_equal(np.concatenate(parts), ref)
    np.testing.assert_array_equal(z, zf)
