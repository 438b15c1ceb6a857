"""Synthetic logs made from the model itself (for tests that must not depend on the simulator).

A smooth q(t) (sums of sines inside the joint ranges), tau from rig.arm.inverse_dynamics,
chamber pressures that give mu(q) F_L = tau, then optional noise and quantisation.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from hydrolog.io.log import Log, LogMeta


def smooth_q(t, rig, seed=0):
    rng = np.random.default_rng(seed)
    lo = np.array([j.q_min for j in rig.joints])
    hi = np.array([j.q_max for j in rig.joints])
    mid, amp = (lo + hi) / 2, (hi - lo) / 2 * 0.6
    q = np.zeros((len(t), 4))
    qd = np.zeros_like(q)
    qdd = np.zeros_like(q)
    for i in range(4):
        for _ in range(3):
            w = rng.uniform(0.2, 1.2)
            a = amp[i] / 3 * rng.uniform(0.5, 1.0)
            ph = rng.uniform(0, 2 * np.pi)
            q[:, i] += a * np.sin(w * t + ph)
            qd[:, i] += a * w * np.cos(w * t + ph)
            qdd[:, i] += -a * w * w * np.sin(w * t + ph)
        q[:, i] += mid[i]
    return q, qd, qdd


def synth_log(rig, mass, duration=20.0, seed=0, noise=True, load_schedule=None, p_mean=3.0e6):
    """A Log of ``duration`` s at the rig's sample time; ``load_schedule`` [(t, kg), ...]."""
    ts = rig.sample_time
    t = np.arange(int(round(duration / ts)) + 1) * ts
    q, qd, qdd = smooth_q(t, rig, seed)
    m = np.full(len(t), float(mass))
    for t0, kg in (load_schedule or []):
        m[t >= t0] = kg
    arm, acts = rig.arm, rig.actuators
    tau = np.array([arm.inverse_dynamics(q[k], qd[k], qdd[k], m[k]) for k in range(len(t))])
    F = tau / acts.mu(q)
    # pa A_a - pb A_b = F with pa + pb = 2 p_mean (split the force about a mean pressure)
    pb = (2 * p_mean * acts.area_a - F) / (acts.area_a + acts.area_b)
    pa = 2 * p_mean - pb
    rng = np.random.default_rng(seed + 1000)
    if noise:
        s = rig.sensors
        lsb = 2 * np.pi / 2**s.angle_bits
        q = np.round((q + rng.normal(0, s.angle_noise, q.shape)) / lsb) * lsb
        plsb = s.pressure_max / 2**s.pressure_bits
        pa = np.round((pa + rng.normal(0, s.pressure_noise, pa.shape)) / plsb) * plsb
        pb = np.round((pb + rng.normal(0, s.pressure_noise, pb.shape)) / plsb) * plsb
    d = {"t": t}
    for i in range(4):
        d[f"q{i+1}"] = q[:, i]
    for i in range(4):
        d[f"pa{i+1}"] = pa[:, i]
    for i in range(4):
        d[f"pb{i+1}"] = pb[:, i]
    d["m_true"] = m
    return Log(pd.DataFrame(d), LogMeta(source="synthetic", format="synthetic", rig=rig.name,
                                        sample_period=ts))
