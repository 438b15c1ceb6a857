"""Sensor models: noise, quantization and range of the rig's angle and pressure sensors.

Angles: absolute sensors of ``angle_bits`` per turn (MLX90316, 14 bits: 0.022 deg steps)
with Gaussian noise ``angle_noise``; pressures: ``pressure_bits`` ADC over 0..pressure_max
(16 bits over 0-250 bar: 381 Pa steps) with Gaussian noise ``pressure_noise``, clipped to
the sensor's range.  The supply pressure is read by a sensor of the same kind.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Measurement:
    """One reading of the rig's sensors (the fields of a Sample, without qref).

    t : s;  q : shape (n,), rad;  pa, pb : shape (n,), Pa;  ps : Pa
    """

    t: float
    q: np.ndarray
    pa: np.ndarray
    pb: np.ndarray
    ps: float


def quantize(x, lsb: float):
    """Round ``x`` to the nearest multiple of ``lsb`` (same shape as x)."""
    return np.round(np.asarray(x, float) / lsb) * lsb


def read_angle(q, sensors, noise):
    """Angle sensor reading, rad: quantized (q + noise) at 2 pi / 2^bits per step."""
    return quantize(q + noise, 2.0 * np.pi / 2**sensors.angle_bits)


def read_pressure(p, sensors, noise):
    """Pressure sensor reading, Pa: (p + noise) clipped to [0, pressure_max], quantized."""
    lsb = sensors.pressure_max / 2**sensors.pressure_bits
    return quantize(np.clip(p + noise, 0.0, sensors.pressure_max), lsb)


def measure(state, sensors, rng=None) -> Measurement:
    """Read the sensors on plant ``state``.

    Parameters
    ----------
    state : PlantState
    sensors : hydrolog.rig.Sensors
    rng : numpy.random.Generator or None: None gives the exact state (``--ideal``)

    The draws are made in a fixed order (q, pa, pb, ps), so a seed gives one noise stream.
    """
    if rng is None:
        return Measurement(t=state.t, q=state.q.copy(), pa=state.pa.copy(), pb=state.pb.copy(),
                           ps=float(state.ps))
    n = len(state.q)
    # one draw for all of them, in that order: the same numbers as normal(0, sigma, n) for q,
    # pa and pb and normal(0, sigma) for ps in turn (numpy draws loc + scale z element by element)
    z = rng.standard_normal(3 * n + 1)
    p = read_pressure(np.append(np.concatenate([state.pa, state.pb]), state.ps),
                      sensors, sensors.pressure_noise * z[n:])
    return Measurement(t=state.t, q=read_angle(state.q, sensors, sensors.angle_noise * z[:n]),
                       pa=p[:n], pb=p[n:2 * n], ps=float(p[2 * n]))
