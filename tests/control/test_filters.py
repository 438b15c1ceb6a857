"""control/filters.py's fading-memory tracker against filterpy's FadingMemoryFilter (order 2), the
library form of the same Brookner filter: ours is vectorised over the joints and takes each
sample's own dt, filterpy's is one scalar signal at a fixed dt."""

import numpy as np
import pytest
from filterpy.memory import FadingMemoryFilter as Reference
from hypothesis import given, settings
from hypothesis import strategies as st

from hydrolog.control.filters import FadingMemoryFilter


@settings(max_examples=25, deadline=None)
@given(bandwidth=st.floats(2.0, 80.0), dt=st.sampled_from([0.001, 0.01, 0.025]),
       seed=st.integers(0, 2**31 - 1))
def test_vectorised_tracker_equals_filterpy_per_joint(bandwidth, dt, seed):
    rng = np.random.default_rng(seed)
    n, N = 4, 120
    t = np.arange(N) * dt
    z = (rng.uniform(-1, 1, n) + np.outer(t, rng.uniform(-1, 1, n)) + np.outer(t**2, rng.uniform(-2, 2, n))
         + rng.normal(0, 1e-3, (N, n)))
    ours = FadingMemoryFilter(n, bandwidth, dt)
    refs = [Reference(np.array([z[0, j], 0.0, 0.0]), dt, order=2, beta=np.exp(-bandwidth * dt))
            for j in range(n)]
    ours.update(z[0], dt)
    for k in range(1, N):
        x, v, a = ours.update(z[k], dt)
        for j, r in enumerate(refs):
            r.update(z[k, j])
            np.testing.assert_allclose([x[j], v[j], a[j]], r.x, rtol=1e-10, atol=1e-9)


def test_a_changed_step_changes_the_gains_as_a_fresh_fixed_step_filter_would():
    bw, z0, z1 = 25.0, np.array([0.1]), np.array([0.12])
    for dt in (0.02, 0.03):
        ours = FadingMemoryFilter(1, bw, 0.025)
        ours.update(z0, dt)
        x, v, a = ours.update(z1, dt)
        ref = Reference(np.array([0.1, 0.0, 0.0]), dt, order=2, beta=np.exp(-bw * dt))
        ref.update(0.12)
        assert [x[0], v[0], a[0]] == pytest.approx(list(ref.x), rel=1e-12)


@pytest.mark.parametrize("bandwidth, dt", [(25.0, 0.025), (62.5, 0.01), (125.0, 0.005)])
def test_velocity_response_is_the_trackers_steady_state_gain_on_a_sinusoid(bandwidth, dt):
    """filters.velocity_response (used by the tuning rule) against the tracker run on sin(omega t)."""
    from hydrolog.control.filters import velocity_response

    omegas = np.array([3.0, 0.8 * bandwidth, 2.5 * bandwidth])
    got = velocity_response(bandwidth, dt, omegas)
    for w, g in zip(omegas, got):
        n_per = 2 * np.pi / (w * dt)
        N = int(60 * n_per) + 2000
        t = np.arange(N) * dt
        f = FadingMemoryFilter(1, bandwidth, dt)
        v = np.array([f.update(np.array([np.sin(w * tk)]), dt)[1][0] for tk in t])
        tail = t > t[-1] - 20 * n_per * dt
        basis = np.column_stack([np.sin(w * t[tail]), np.cos(w * t[tail])])  # the amplitude, not the sampled peak
        ab = np.linalg.lstsq(basis, v[tail], rcond=None)[0]
        np.testing.assert_allclose(np.hypot(*ab) / w, g, rtol=1e-6)
    assert got[0] > 0.95 and got[2] < got[1]
