"""Sensor models: noise, quantization and range of the rig's angle and pressure sensors.

Angles: absolute sensors of ``angle_bits`` per turn (MLX90316, 14 bits: 0.022 deg steps)
with Gaussian noise ``angle_noise``; pressures: ``pressure_bits`` ADC over 0..pressure_max
(16 bits over 0-250 bar: 381 Pa steps) with Gaussian noise ``pressure_noise``, clipped to
the sensor's range.  The supply pressure is read by a sensor of the same kind.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydrolog.compiled import jit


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


def noise_width(n: int) -> int:
    """Standard normal draws per reading of ``n`` joints: q, pa, pb (n each) and ps."""
    return 3 * n + 1


def sensor_constants(sensors) -> tuple[float, float, float, float, float]:
    """(angle step rad, pressure step Pa, pressure range Pa, angle sigma rad, pressure sigma Pa)
    of a :class:`hydrolog.rig.Sensors`, as :func:`read_sensors` takes them."""
    return (sensors.angle_step, sensors.pressure_step,
            float(sensors.pressure_max), float(sensors.angle_noise), float(sensors.pressure_noise))


@jit
def read_sensors(q, pa, pb, ps, z, lsb_q, lsb_p, p_max, sig_q, sig_p, out):
    """The readings of one sample into ``out`` (shape (3 n + 1,): q, pa, pb, ps).

    Angles: ``q + sig_q z`` rounded to the nearest multiple of ``lsb_q``; pressures (pa, pb,
    then ps): ``p + sig_p z`` clipped to [0, p_max], rounded to the nearest multiple of
    ``lsb_p`` (ties to even, as numpy's round).  ``z`` : shape (3 n + 1,), standard normal
    draws in that order.
    """
    n = q.shape[0]
    for i in range(n):
        out[i] = np.rint((q[i] + sig_q * z[i]) / lsb_q) * lsb_q
    for k in range(2 * n + 1):
        p = pa[k] if k < n else (pb[k - n] if k < 2 * n else ps)
        v = p + sig_p * z[n + k]
        v = min(max(v, 0.0), p_max)
        out[n + k] = np.rint(v / lsb_p) * lsb_p


def measure(state, sensors, rng=None, z=None) -> Measurement:
    """Read the sensors on plant ``state`` (a PlantState: :func:`measure_arrays` on its fields)."""
    return measure_arrays(state.t, state.q, state.pa, state.pb, state.ps, sensors, rng, z)


def measure_arrays(t, q, pa, pb, ps, sensors, rng=None, z=None) -> Measurement:
    """Read the sensors on the plant state ``q, pa, pb, ps`` at ``t``.

    Parameters
    ----------
    t : s;  q : ndarray, shape (n,), rad;  pa, pb : ndarray, shape (n,), Pa;  ps : Pa
    sensors : hydrolog.rig.Sensors, or its :func:`sensor_constants`
    rng : numpy.random.Generator or None: None (and no ``z``) gives the exact state (``--ideal``)
    z : ndarray, shape (3 n + 1,), or None: the sample's standard normal draws, when the caller
        drew them (numpy draws a block of standard normals element by element, so rows of
        ``rng.standard_normal((K, 3 n + 1))`` are the numbers of K calls with ``rng``)

    The draws are made in a fixed order (q, pa, pb, ps), so a seed gives one noise stream.
    """
    if rng is None and z is None:
        return Measurement(t=t, q=q.copy(), pa=pa.copy(), pb=pb.copy(), ps=float(ps))
    n = len(q)
    if z is None:
        z = rng.standard_normal(noise_width(n))
    out = np.empty(noise_width(n))
    consts = sensors if isinstance(sensors, tuple) else sensor_constants(sensors)
    read_sensors(q, pa, pb, float(ps), z, *consts, out)
    return Measurement(t=t, q=out[:n], pa=out[n:2 * n], pb=out[2 * n:3 * n], ps=float(out[3 * n]))
