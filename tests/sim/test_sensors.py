"""Sensor models: quantization steps, ranges, noise level, exact readings without a generator."""

import dataclasses

import numpy as np

from hydrolog.sim.plant import PlantState
from hydrolog.sim.sensors import measure


def _state(q, p):
    return PlantState(t=1.0, q=np.asarray(q, float), qd=np.zeros(4), pa=np.asarray(p, float),
                      pb=np.asarray(p, float) * 0.5, spool=np.zeros(4), ps=8.5e6)


def test_readings_are_quantized_to_the_sensor_steps(rig):
    m = measure(_state([0.1, 0.2, -0.3, 0.4], [1e6, 2e6, 3e6, 4e6]), rig.sensors, np.random.default_rng(0))
    lsb_q = 2 * np.pi / 2**14
    lsb_p = 25e6 / 2**16
    np.testing.assert_allclose(m.q / lsb_q, np.round(m.q / lsb_q), atol=1e-9)
    np.testing.assert_allclose(m.pa / lsb_p, np.round(m.pa / lsb_p), atol=1e-9)
    assert m.ps / lsb_p == np.round(m.ps / lsb_p)


def test_pressure_readings_clip_to_the_sensor_range(rig):
    m = measure(_state(np.zeros(4), [-1e5, 0.0, 3e7, 1e6]), rig.sensors, np.random.default_rng(1))
    assert np.all(m.pa >= 0) and np.all(m.pa <= 25e6)
    assert m.pa[2] > 24.8e6  # a pressure above full scale reads full scale


def test_noise_has_the_rig_sigmas(rig):
    rng = np.random.default_rng(2)
    s = _state([0.1, 0.2, -0.3, 0.4], [5e6] * 4)
    # the rig's angle noise (1.5e-4 rad) is below one 14-bit step, where the step's own
    # variance is not lsb^2/12; check the noise model with a sigma well above the step
    sensors = dataclasses.replace(rig.sensors, angle_noise=2e-3)
    reads = [measure(s, sensors, rng) for _ in range(4000)]
    q = np.array([r.q for r in reads])
    pa = np.array([r.pa for r in reads])
    # quantization adds lsb^2/12 to the variance
    sq = np.sqrt(sensors.angle_noise**2 + (2 * np.pi / 2**14) ** 2 / 12)
    np.testing.assert_allclose(q.std(0), sq, rtol=0.08)
    np.testing.assert_allclose(pa.std(0), rig.sensors.pressure_noise, rtol=0.08)
    np.testing.assert_allclose(q.mean(0), s.q, atol=1e-4)


def test_no_generator_gives_the_exact_state(rig):
    s = _state([0.1, 0.2, -0.3, 0.4], [1.234567e6] * 4)
    m = measure(s, rig.sensors, None)
    np.testing.assert_array_equal(m.q, s.q)
    np.testing.assert_array_equal(m.pa, s.pa)
    assert m.ps == s.ps
