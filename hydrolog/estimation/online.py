"""The estimator's per-sample front end, compiled: measured torque (eq. 2), the velocity and
regressor filters (eq. 31), the raw channels and the filtered regressor (eq. 32) of one sample.

:meth:`hydrolog.estimation.estimator.PayloadEstimator.update` calls :func:`sample_channels`
once per sample (DIARC, replay and live mode step it so), in place of the batched
``raw_channels`` / ``filtered_regressor`` that the whole-log path runs on arrays; the layout of
the 56 channels and of Phi is theirs (estimator.py module notes), the kernel's momenta are its
one scalar form (:func:`hydrolog.model.scalar.terms`, one sample) and the filter step is
:func:`hydrolog.estimation.filters.lowpass_step`.  Compiled by numba when it imports, plain
Python otherwise (:func:`hydrolog.compiled.jit`); tests/estimation/test_estimator.py checks the
per-sample path against the whole-log path, and tests/control/test_law.py the compiled form
against plain Python in closed loop.

Arrays: ``geo`` (len(GEO), 4) the actuators (rows :data:`GEO`); ``fq`` (2, 8) the velocity
filter's state (filtered and previous input of q and tau), ``fx`` (2, 56) the regressor
filter's; ``s_held`` (4,) the Coulomb sign held at rest; ``x``, ``xf`` (56,) the sample's raw
and filtered channels; ``y`` (4,) and ``Phi`` (4, 17), written when ``learn``.
"""

from __future__ import annotations

import numpy as np

from hydrolog.compiled import jit
from hydrolog.estimation.filters import lowpass_step
from hydrolog.model.actuators import GEOMETRY_ARGS, cylinder_geometry
from hydrolog.model.scalar import O_F, O_P, OUT, WANT_MOMENTA, terms

#: rows of ``geo``
GEO = (*GEOMETRY_ARGS, "area_a", "area_b")

_step = jit(lowpass_step)


def pack_geometry(acts) -> np.ndarray:
    """``geo`` of an :class:`hydrolog.model.actuators.ActuatorSet` (rows :data:`GEO`)."""
    rows = {**acts.geometry_args(), "area_a": acts.area_a, "area_b": acts.area_b}
    return np.ascontiguousarray([np.asarray(rows[k], float) for k in GEO])


@jit
def sample_channels(kw, geo, q, pa, pb, restart, cq, cx, sigma_v, sigma, eps, hold,
                    fq, fx, s_held, x, xf, learn, y, Phi):
    """One sample through eq. 2, 31 and 32 (see the module notes for the arrays).

    kw : the unit-mass bodies as the kernel's scalar form takes them (``Kernel.kw``,
    :func:`hydrolog.model.scalar.fold`);
    q : (4,) rad; pa, pb : (4,) Pa; restart : the filters start at rest on this sample;
    cq, cx : (3,) the exact first-order-hold coefficients (a, b0, b1) of the velocity filter
    (sigma_v) and of the regressor filter (sigma) for this step (``foh_coeffs``); eps, hold :
    rad/s, the Coulomb sign's smoothing and hold band (``coulomb_sign``).
    """
    qt = np.empty(8)
    for j in range(4):
        mu, _ = cylinder_geometry(q[j], geo[0, j], geo[1, j], geo[2, j], geo[3, j], geo[4, j], geo[5, j],
                                  geo[6, j], geo[7, j])
        qt[j] = q[j]
        qt[4 + j] = mu * (pa[j] * geo[8, j] - pb[j] * geo[9, j])  # eq. 2: tau = mu (pa A_a - pb A_b)
    qd = np.zeros(4)
    if restart:
        for i in range(8):
            fq[0, i] = qt[i]
            fq[1, i] = qt[i]
    else:
        for i in range(8):
            fq[0, i] = _step(fq[0, i], fq[1, i], qt[i], cq[0], cq[1], cq[2])  # eq. 31
            fq[1, i] = qt[i]
        for j in range(4):
            qd[j] = (q[j] - fq[0, j]) / sigma_v  # velocity: s/(sigma_v s+1)[q] = d/dt q_v
    # p_b = M_b qd and G_b - k_b of every body at the filtered angle: channels 4..43
    mom = np.empty((5, OUT))
    terms(kw, fq[0, 0:4], qd, qd, qd, WANT_MOMENTA, mom)
    for b in range(5):
        for i in range(4):
            x[4 + 4 * b + i] = mom[b, O_P + i]
            x[24 + 4 * b + i] = mom[b, O_F + i]
    for j in range(4):
        x[j] = fq[0, 4 + j]
        if restart:
            s = 0.0  # at rest, nothing held yet
        elif hold <= 0 or abs(qd[j]) >= hold:
            s = np.tanh(qd[j] / eps)
        else:
            s = s_held[j]  # below the hold band: the sign it had (coulomb_sign)
        x[44 + j] = s
        s_held[j] = s
        x[48 + j] = qd[j]
        x[52 + j] = 1.0
    for i in range(56):
        if restart:
            fx[0, i] = x[i]
        else:
            fx[0, i] = _step(fx[0, i], fx[1, i], x[i], cx[0], cx[1], cx[2])  # eq. 31
        fx[1, i] = x[i]
        xf[i] = fx[0, i]
    if learn:
        for j in range(4):
            y[j] = xf[j]
            for c in range(17):
                Phi[j, c] = 0.0
            # eq. 32 per body: s/(sigma s+1)[p_b] + 1/(sigma s+1)[G_b - k_b]; payload first
            Phi[j, 0] = (x[20 + j] - xf[20 + j]) / sigma + xf[40 + j]
            for b in range(4):
                Phi[j, 1 + b] = (x[4 + 4 * b + j] - xf[4 + 4 * b + j]) / sigma + xf[24 + 4 * b + j]
            Phi[j, 5 + j] = xf[44 + j]
            Phi[j, 9 + j] = xf[48 + j]
            Phi[j, 13 + j] = xf[52 + j]
