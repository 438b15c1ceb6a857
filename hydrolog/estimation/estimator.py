"""The online payload estimator: filtered regressor (eq. 30-32), RLS (eq. 34-36), gain reset
(eq. 37-38) and the payload's 95 % interval, one sample at a time.

Measured torque from the chamber pressures, ``tau = mu(q) (pa A_a - pb A_b)`` (eq. 2).  Angles
and torques first pass the velocity filter ``F_v = 1/(sigma_v s + 1)``: ``q_v = F_v[q]`` and
``qd_v = s F_v[q]`` are then an exact position/velocity pair (qd_v is the derivative of q_v),
so the regressor is evaluated on a consistent trajectory and compared with ``F_v[tau]``
(the filter and the dynamics commute to second order in sigma_v, where mixing a lagged
velocity with unlagged torques would err to first order).  Per body the filtered column

    phi_b = s/(sigma s + 1)[M_b qd] + 1/(sigma s + 1)[G_b - C_b^T qd]        (eq. 32)

(see :mod:`hydrolog.estimation.regressor`), the friction columns ``1/(sigma s+1)[tanh(qd/eps)]``,
``1/(sigma s+1)[qd]`` and the offsets ``1/(sigma s+1)[1]``; the torque filtered alike.  The
parameters that are not estimated (a config choice) are taken from the rig file and their
part is subtracted from the filtered torque.

Interval: the RLS gain P is the inverse of the exponentially weighted information, so the
payload's variance is ``s^2 P_11 / (1 + lambda)`` (the weighted-LS sandwich with weights
lambda^k), with ``s^2`` the weighted residual variance.  The filtered 40 Hz residuals are
strongly autocorrelated, which a naive interval ignores; the variance is multiplied by the
integrated autocorrelation time of the payload score ``phi_t^T e`` estimated by batch means
(Flegal and Jones 2010; the effective-sample-size correction), and an optional systematic
part is added in quadrature (``ci_floor_kg``, ``ci_floor_rel``).

Rig-file tolerances: the parameters taken from the rig file (theta_X, not estimated) are
known only within the file's ``[tolerances]`` (:class:`hydrolog.rig.Tolerances`).  An error
d theta_X moves the least-squares payload by ``s^T d theta_X`` with the sensitivity

    s = -[P S_X]_0,    S_X = sum_k lambda^k Phi_E,k^T Phi_X,k

(P the RLS gain, the inverse weighted information of the estimated columns; S_X their
weighted cross information with the fixed columns, forgotten alike).  With theta_X,i uniform
within +-h_i, the payload's tolerance variance is ``sum_i (s_i h_i)^2 / 3``; it is added to
the interval's variance unless the rig file is calibrated (docs/verdicts.md).

Excitation: ``1 / (R_11 P_11)`` with R_11 the payload's own weighted information: the share
of the payload's information that the other estimated parameters do not explain (one over
the variance inflation factor).  1 is perfect; near 0 the payload is collinear with the
others (a constant offset over point-to-point motion, docs/design.md) and the estimate wanders.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
import pandas as pd

from hydrolog.compiled import HAVE_NUMBA, jit
from hydrolog.errors import EstimationError
from hydrolog.estimation.batch import excitation_report, normal_matrix
from hydrolog.estimation.config import ESTIMATE_SETS, EstimatorConfig, load_estimator_config
from hydrolog.estimation.detect import LoadChangeDetector, detect_scalar_c
from hydrolog.estimation.filters import foh_coeffs, foh_steps, lowpass_piece, rest_state
from hydrolog.estimation.online import pack_geometry, sample_channels
from hydrolog.estimation.regressor import BodyTerms
from hydrolog.estimation.rls import NO_BOUND, RLS, rls_step as rls_step_c
from hydrolog.estimation.verdict import judge, model_fit
from hydrolog.io.plausibility import check_log
from hydrolog.metrics.segments import estimate_summary
from hydrolog.model.kernel import THETA
from hydrolog.step import Sample, warm_up
from hydrolog.trace import ESTIMATE_BLOCKS, TraceRecorder, block_columns, trace_log

#: indices of eq. 6's parameter groups among the 17 columns of Arm.regressor (model.kernel.THETA)
GROUPS = {g: THETA.indices(g) for g in ("m_t", "m", "Fc", "Fv", "off")}
#: the (sample, joint, column) index of the per-joint diagonal groups of Phi
_ALL = (slice(None),)
_COULOMB = _ALL + THETA.diagonal(THETA.coulomb)
_VISCOUS = _ALL + THETA.diagonal(THETA.viscous)
_OFFSETS = _ALL + THETA.diagonal(THETA.offsets)
N_CH = 56  # filtered channels: tau (4), p_b (5x4), G_b - k_b (5x4), tanh (4), qd (4), ones (4)
Z95 = 1.959963984540054


def parameter_tolerances(rig) -> np.ndarray:
    """Half-widths of the rig file's parameters in Arm.param_names order, shape (17,).

    From ``rig.tolerances``: link masses and friction relative to the file's values, offsets
    absolute (N m); the payload (index 0) has none.
    """
    tol = rig.tolerances
    h = np.zeros(THETA.size)
    for i, j in enumerate(rig.joints):
        h[GROUPS["m"][i]] = tol.link_mass * abs(j.link.mass)
        h[GROUPS["Fc"][i]] = tol.friction * abs(j.friction.coulomb)
        h[GROUPS["Fv"][i]] = tol.friction * abs(j.friction.viscous)
        h[GROUPS["off"][i]] = tol.offset
    return h


def coulomb_sign(qd, eps: float, hold: float = 0.0, s0=None):
    """Smooth sign of the Coulomb column with a Dahl-type memory at rest, shape (N, 4).

    ``tanh(qd/eps)`` while a joint moves faster than ``hold`` rad/s; below, the value it had
    when it slowed down is kept (presliding friction keeps its state at rest, as in the Dahl
    and LuGre models; a seal that stopped moving down still holds the arm up).  ``s0`` (4,)
    is the held value before the first sample (0 at a start).
    """
    s = np.tanh(qd / eps)
    if hold <= 0:
        return s
    N = s.shape[0]
    moving = np.abs(qd) >= hold
    idx = np.where(moving, np.arange(N)[:, None], -1)
    np.maximum.accumulate(idx, axis=0, out=idx)
    s0 = np.zeros(s.shape[1]) if s0 is None else np.asarray(s0, float)
    return np.where(idx >= 0, np.take_along_axis(s, np.maximum(idx, 0), 0), s0)


def raw_channels(q, qd, tau, bt: BodyTerms, eps: float, hold: float = 0.0, s0=None):
    """The unfiltered channels of the regressor, shape (N, 56).

    q, qd : (N, 4) rad, rad/s; tau : (N, 4) N m.  Layout: tau, p_b = M_b qd (bodies 0..4),
    G_b - C_b^T qd (bodies 0..4), Coulomb sign (:func:`coulomb_sign`), qd, ones.
    """
    q = np.atleast_2d(q)
    qd = np.atleast_2d(qd)
    N = q.shape[0]
    x = np.empty((N, N_CH))
    x[:, 0:4] = tau
    bt.parts(q, qd, x[:, 4:24], x[:, 24:44])  # p_b, G_b - k_b
    x[:, 44:48] = coulomb_sign(qd, eps, hold, s0)
    x[:, 48:52] = qd
    x[:, 52:56] = 1.0
    return x


def filtered_regressor(x, xf, sigma: float):
    """Filtered torque and regressor of eq. 32 from raw and filtered channels.

    x, xf : (N, 56).  Returns y : (N, 4) N m and Phi : (N, 4, 17) in Arm.param_names order.
    One compiled loop when numba imports (:data:`regressor_rows`, the same arithmetic).
    """
    N = x.shape[0]
    L = THETA
    if HAVE_NUMBA:
        Phi = np.empty((N, 4, L.size))
        regressor_rows(x, xf, float(sigma), L.payload, L.link_masses.start, L.coulomb.start,
                       L.viscous.start, L.offsets.start, Phi)
        return xf[:, 0:4], Phi
    body = ((x[:, 4:24] - xf[:, 4:24]) / sigma + xf[:, 24:44]).reshape(N, 5, 4)  # eq. 32
    Phi = np.zeros((N, 4, L.size))
    Phi[:, :, L.payload] = body[:, 4]  # payload m_t
    Phi[:, :, L.link_masses] = np.swapaxes(body[:, :4], 1, 2)  # link masses
    Phi[_COULOMB] = xf[:, 44:48]
    Phi[_VISCOUS] = xf[:, 48:52]
    Phi[_OFFSETS] = xf[:, 52:56]
    return xf[:, 0:4], Phi


def _regressor_rows(x, xf, sigma, i_payload, i_links, i_coulomb, i_viscous, i_offsets, Phi):
    """:func:`filtered_regressor`'s Phi (N, 4, 17) written sample by sample (plain loops,
    compiled as :data:`regressor_rows`); ``i_*`` are where THETA puts each group."""
    N = x.shape[0]
    m = Phi.shape[1]
    for n in range(N):
        for i in range(m):
            for c in range(Phi.shape[2]):
                Phi[n, i, c] = 0.0
            for b in range(5):
                v = (x[n, 4 + 4 * b + i] - xf[n, 4 + 4 * b + i]) / sigma + xf[n, 24 + 4 * b + i]  # eq. 32
                if b == 4:
                    Phi[n, i, i_payload] = v
                else:
                    Phi[n, i, i_links + b] = v
            Phi[n, i, i_coulomb + i] = xf[n, 44 + i]
            Phi[n, i, i_viscous + i] = xf[n, 48 + i]
            Phi[n, i, i_offsets + i] = xf[n, 52 + i]


regressor_rows = jit(_regressor_rows)


def _weighted_rows(Y, Ph, w0, E, X, fixed, v_min, rest_weight, i_viscous, yE, PhiE, g, PhiX):
    """:meth:`PayloadEstimator.rows` sample by sample (plain loops, compiled as
    :data:`weighted_rows`): Y (k, m), Ph (k, m, 17) in; yE (k, m), PhiE (k, m, n), g (k,),
    PhiX (k, m, 17 - n) written.  ``i_viscous``: the viscous group's first column (the
    filtered qd on the diagonal)."""
    k, m, _ = Ph.shape
    for j in range(k):
        gj = 0.0
        for i in range(m):
            w = w0[i]
            if v_min > 0 and not abs(Ph[j, i, i_viscous + i]) >= v_min:
                w = w * rest_weight
            fx = 0.0
            for c in range(X.shape[0]):
                fx += Ph[j, i, X[c]] * fixed[c]
                PhiX[j, i, c] = Ph[j, i, X[c]] * w
            yE[j, i] = w * (Y[j, i] - fx)
            for c in range(E.shape[0]):
                PhiE[j, i, c] = Ph[j, i, E[c]] * w
            gj += PhiE[j, i, 0] * PhiE[j, i, 0]
        g[j] = gj


weighted_rows = jit(_weighted_rows)


def _block_statistics(yE, PhiE, g, theta, dts, lams, m_max, detect, det, st, B, tau,
                      threshold_kg, threshold_rel, hold, refractory):
    """Per-sample part of one RLS block: a priori residuals, eq. 37's detection and the
    interval statistics (plain loops, compiled as :data:`block_statistics`).

    yE : (k, 4); PhiE : (k, 4, n); g : (k,) payload column's squared norm; theta : (n,) the
    estimate at the block's start; dts, lams : (k,) s and forgetting factors; m_max : kg.
    ``det`` (dm_f, above, quiet) is the detector's state and ``st`` (s2, u2, bsum, bn, b2,
    kappa, s2 set, b2 set) the residual variance, payload-score variance and batch means
    (block length B samples), both updated in place.  Every sample's payload residual
    ``dm = phi_t^T e / phi_t^T phi_t`` (eq. 37, in kg) feeds the detector, clipped to what keeps
    the payload in [0, m_max] (a residual asking for more is model error).

    Returns (index of the first sample that declared a load change or -1, its dm, the last dm).
    """
    k, m, n = PhiE.shape
    m_hat = theta[0]
    j_ev = -1
    dm_ev = 0.0
    dmj = 0.0
    s2, u2, bsum, bn, b2, kappa = st[0], st[1], st[2], st[3], st[4], st[5]
    s2_set, b2_set = st[6] != 0.0, st[7] != 0.0
    for j in range(k):
        uj = 0.0
        eej = 0.0
        for i in range(m):
            ph = 0.0
            for c in range(n):
                ph += PhiE[j, i, c] * theta[c]
            e = yE[j, i] - ph  # a priori residual
            uj += PhiE[j, i, 0] * e  # payload score
            eej += e * e
        eej = eej / 4.0
        dmj = uj / g[j] if g[j] > 1e-9 else 0.0  # eq. 37's residual, in kg
        lam = lams[j]
        dm_eff = min(max(dmj, -m_hat), m_max - m_hat)
        if detect:
            det[0], det[1], det[2], fired = detect_scalar_c(det[0], det[1], det[2], dm_eff, dts[j], m_hat,
                                                            tau, threshold_kg, threshold_rel, hold, refractory)
            if fired and j_ev < 0:
                j_ev, dm_ev = j, dmj
        # interval statistics: residual variance and batch-means autocorrelation time
        if not s2_set:
            s2, u2 = eej, uj * uj
            s2_set = True
        else:
            s2 = lam * s2 + (1.0 - lam) * eej
            u2 = lam * u2 + (1.0 - lam) * uj * uj
        bsum += uj
        bn += 1.0
        if bn == B:
            bm = bsum / B
            lb = lam**B
            if b2_set:
                b2 = lb * b2 + (1.0 - lb) * bm * bm
            else:
                b2 = bm * bm
                b2_set = True
            bsum, bn = 0.0, 0.0
            if u2 > 0:
                kappa = min(max(B * b2 / u2, 1.0), float(B))
    st[0], st[1], st[2], st[3], st[4], st[5] = s2, u2, bsum, bn, b2, kappa
    st[6] = 1.0 if s2_set else 0.0
    st[7] = 1.0 if b2_set else 0.0
    return j_ev, dm_ev, dmj


block_statistics_c = jit(_block_statistics)


def _learn_blocks(k, yE, PhiE, g, PhiX, dts, lams, theta, P, P0, bound, lo, hi, SX, det, st, sc,
                  m_max, detect, B, tau, threshold_kg, threshold_rel, hold, refractory,
                  ci_floor_kg, ci_floor_rel, tol_X, out, ev_j, ev_dm, ev_m):
    """RLS, detection and the interval on consecutive blocks of k samples (the body of
    :meth:`PayloadEstimator._learn_rows`; plain loops, compiled as :data:`learn_blocks`).

    yE : (nb k, 4); PhiE : (nb k, 4, n); g : (nb k,); PhiX : (nb k, 4, 17 - n); dts, lams :
    (nb k,).  The state is updated in place: theta (n,), P (n, n) (eq. 34-36, bounds
    ``bound``, ``lo``, ``hi`` of shape (0,) for none; P0 (n,) the initial gains of eq. 38),
    SX (n, 17 - n) the cross information, det and st (:func:`_block_statistics`) and sc
    (R00, last dm, tolerance half-width kg).  Per block b, ``out[b]`` gets m_hat, m_lo, m_hi
    (kg), excitation and theta (n,), and ``ev_j[b]`` the sample of a detected load change
    (-1: none) with its residual ``ev_dm[b]`` and the estimate before it ``ev_m[b]`` (kg).
    """
    n = theta.shape[0]
    nx = SX.shape[1]
    nb = yE.shape[0] // k
    m = yE.shape[1]
    has_bound = bound.shape[0] != 0
    has_tol = False
    for i in range(nx):
        if tol_X[i] != 0.0:
            has_tol = True
    for b in range(nb):
        a0 = b * k
        a1 = a0 + k
        m_before = theta[0]
        j_ev, dm_ev, sc[1] = block_statistics_c(yE[a0:a1], PhiE[a0:a1], g[a0:a1], theta, dts[a0:a1],
                                                lams[a0:a1], m_max, detect, det, st, B, tau,
                                                threshold_kg, threshold_rel, hold, refractory)
        ev_j[b], ev_dm[b], ev_m[b] = j_ev, dm_ev, m_before
        lam_b = 1.0
        for j in range(a0, a1):
            lam_b *= lams[j]
        if j_ev >= 0:
            for i in range(n):  # eq. 38: Gamma_1 <- Gamma_bar_1
                P[0, i] = 0.0
                P[i, 0] = 0.0
            P[0, 0] = P0[0]
            sc[0] = 1.0 / P0[0]
            for i in range(nx):
                SX[0, i] = 0.0  # the payload's past cross information goes with its gain
        lam0 = 1.0 if (has_bound and P[0, 0] > bound[0]) else lam_b  # payload's forgetting
        rls_step_c(theta, P, np.ascontiguousarray(PhiE[a0:a1]).reshape(k * m, n),
                   np.ascontiguousarray(yE[a0:a1]).reshape(k * m), lam_b, bound, lo, hi)
        gs = 0.0
        for j in range(a0, a1):
            gs += g[j]
        sc[0] = lam0 * sc[0] + gs
        acc = np.zeros((n, nx))  # this block's cross information, summed over (j, i) in order
        for j in range(a0, a1):
            for i in range(m):
                for r in range(n):
                    pe = PhiE[j, i, r]
                    for c in range(nx):
                        acc[r, c] += pe * PhiX[j, i, c]
        for r in range(n):
            for c in range(nx):
                SX[r, c] = SX[r, c] * lam_b + acc[r, c]
        P00 = P[0, 0]
        var = st[5] * st[0] * P00 / (1.0 + lams[a1 - 1])
        m_hat = theta[0]
        sysm = ci_floor_kg + ci_floor_rel * m_hat
        var_tol = 0.0
        if has_tol:
            for c in range(nx):
                sens = 0.0
                for r in range(n):
                    sens += P[0, r] * SX[r, c]
                var_tol += (-sens * tol_X[c]) ** 2  # kg per unit of each fixed parameter
            var_tol = var_tol / 3.0  # uniform within +-h
        sc[2] = Z95 * math.sqrt(var_tol)
        half = Z95 * math.sqrt(var + sysm * sysm + var_tol)
        out[b, 0] = m_hat
        out[b, 1] = max(m_hat - half, 0.0)
        out[b, 2] = min(m_hat + half, m_max)
        out[b, 3] = min(1.0, 1.0 / (sc[0] * P00)) if P00 > 0 else 0.0
        for i in range(n):
            out[b, 4 + i] = theta[i]


learn_blocks = jit(_learn_blocks)


@dataclass(frozen=True)
class EstimatorStep:
    """What one update gives.

    t : s; m_hat : kg; ci95 : (lo, hi) kg; theta_hat : (17,) in Arm.param_names order;
    excitation : 0..1; updated : whether RLS learnt from this sample; event : a load-change
    event dict or None.
    """

    t: float
    m_hat: float
    ci95: tuple[float, float]
    theta_hat: np.ndarray
    excitation: float
    updated: bool
    event: dict | None = None


class PayloadEstimator:
    """Online payload-mass estimator; one object for replay, the simulator, live mode and DIARC.

    Parameters
    ----------
    rig : hydrolog.rig.Rig, whose link masses, friction and offsets are used for what is not
        estimated and as starting values (a calibrated rig file from ``hydrolog calibrate``)
    config : EstimatorConfig or None (recipes/estimators/default.toml)
    """

    def __init__(self, rig, config: EstimatorConfig | None = None):
        self.rig = rig
        self.cfg = (config or load_estimator_config()).validate()
        cfg = self.cfg
        self.arm = rig.arm
        self.acts = rig.actuators
        self.bt = BodyTerms(self.arm)
        self.ts = float(rig.sample_time)
        self.param_names = self.arm.param_names
        self.theta_rig = self.arm.theta(0.0)
        est = sorted(i for g in ESTIMATE_SETS[cfg.estimate] for i in GROUPS[g])
        self.E = np.array(est, int)
        self.X = np.array([i for i in range(THETA.size) if i not in est], int)
        m_max = rig.payload_max if cfg.payload_max is None else cfg.payload_max
        self.m_max = float(m_max)
        p0 = np.empty(THETA.size)
        p0[GROUPS["m_t"]] = cfg.p0_mass
        p0[GROUPS["m"]] = cfg.p0_link
        p0[GROUPS["Fc"]] = cfg.p0_coulomb
        p0[GROUPS["Fv"]] = cfg.p0_viscous
        p0[GROUPS["off"]] = cfg.p0_offset
        lo = np.full(THETA.size, -np.inf)
        hi = np.full(THETA.size, np.inf)
        lo[THETA.payload], hi[THETA.payload] = 0.0, self.m_max  # eq. 36: payload in [0, m_max]
        for g in (THETA.link_masses, THETA.coulomb, THETA.viscous):
            lo[g] = 0.0  # link masses and friction are not negative
        theta0 = self.theta_rig.copy()
        theta0[THETA.payload] = 0.0  # the paper starts every estimate at 0
        self.theta0 = theta0
        self.w = 1.0 / np.asarray(cfg.torque_scale, float)  # eq. 34's nu: row weights
        self.rls = RLS(theta0[self.E], p0[self.E], bound=cfg.bound_factor * p0[self.E],
                       lo=lo[self.E], hi=hi[self.E])
        self.detector = LoadChangeDetector.from_config(cfg)
        self._T = cfg.forgetting_time if cfg.forgetting_time and math.isfinite(cfg.forgetting_time) else 0.0
        self._block = max(2, int(round(cfg.ci_block / self.ts)))
        self._k = int(cfg.rls_block)
        self._fixed = self.theta_rig[self.X]
        self.tol_X = np.zeros(len(self.X)) if rig.calibration else parameter_tolerances(rig)[self.X]
        self._lam_cache = (None, 1.0)
        self._geo = pack_geometry(self.acts)
        self._x, self._xf = np.empty(N_CH), np.empty(N_CH)
        self._y0, self._Phi0 = np.empty(4), np.empty((4, THETA.size))
        self._c_none = np.zeros(3)
        self._c_dt = None
        self.reset()

    # ---------------------------------------------------------------- state
    def reset(self) -> None:
        """Forget everything: filters, RLS, detector, interval statistics, counters, events."""
        self.rls.reset()
        self.detector.reset()
        # the per-sample filters' state (hydrolog.estimation.online): filtered and previous input
        self._fqs = np.zeros((2, 8))
        self._fxs = np.zeros((2, N_CH))
        self._s_held = np.zeros(4)
        self._t_prev = None
        self._t_seen = None
        self._t_init = None
        self._just_started = False
        self._gap = False
        self.events: list[dict] = []
        self.skipped = 0  # samples with NaN channels
        self.dropped = 0  # samples missing from the time axis (gaps in t)
        self.gaps = 0
        self.n_updates = 0
        self.m_hat = float(self.theta0[THETA.payload])
        self.theta_hat = self.theta0.copy()
        self.ci95 = (0.0, self.m_max)
        self.excitation = 0.0
        self._R00 = 1.0 / self.rls.P0[0]
        # interval statistics (see block_statistics): s2, u2, bsum, bn, b2, kappa, s2 set, b2 set
        self._st = np.array([0.0, 0.0, 0.0, 0.0, 0.0, float(self._block), 0.0, 0.0])
        self.last_dm = 0.0
        self._buf = []
        self._buf_event = None
        self._SX = np.zeros((len(self.E), len(self.X)))  # cross information S_X (module notes)
        self.ci_tol_kg = 0.0  # the rig-file tolerances' part of the 95 % half-width

    def warm_up(self) -> None:
        """Load (or compile) the compiled per-sample path before a timed loop starts, on a copy
        of this estimator (:func:`hydrolog.step.warm_up`)."""
        warm_up(self, self.rig, "update")

    # ---------------------------------------------------------------- one sample
    def update(self, sample) -> EstimatorStep:
        """Take one sample (hydrolog.control.base.Sample or alike: t, q, pa, pb).

        A sample with any NaN in t, q, pa or pb is skipped (counted, estimate held) and the
        filters restart at rest on the next good sample; a step in t longer than
        ``gap_factor`` sample periods counts the missing samples and restarts likewise.
        """
        t = float(sample.t)
        q = np.asarray(sample.q, float)
        pa = np.asarray(sample.pa, float)
        pb = np.asarray(sample.pb, float)
        if not (math.isfinite(t) and np.isfinite(q).all() and np.isfinite(pa).all() and np.isfinite(pb).all()):
            self.skipped += 1
            self._gap = True
            if math.isfinite(t):
                self._t_seen = t
            return self._step(t if math.isfinite(t) else float("nan"), False, None)
        dt = None if self._t_prev is None else t - self._t_prev
        cfg = self.cfg
        restart = self._restart(t, dt)
        if restart:
            cq = cx = self._c_none
        else:
            dt = float(snap_steps(dt, self.ts))
            if dt != self._c_dt:  # the filters' step coefficients, kept while the step does not change
                self._c_dt = dt
                self._cq = np.array(foh_coeffs(cfg.sigma_v, dt))
                self._cx = np.array(foh_coeffs(cfg.sigma, dt))
            cq, cx = self._cq, self._cx
        self._t_prev = t
        self._t_seen = t
        learn = t - self._t_init >= cfg.warmup - 1e-12 and dt is not None and not self._just_started
        y, Phi = (np.empty(4), np.empty((4, THETA.size))) if learn else (self._y0, self._Phi0)
        # eq. 2, 31, 32 for this sample (compiled: hydrolog.estimation.online)
        sample_channels(self.arm.kernel.kw, self._geo, q, pa, pb, restart, cq, cx,
                        cfg.sigma_v, cfg.sigma, cfg.coulomb_eps, cfg.coulomb_hold, self._fqs, self._fxs,
                        self._s_held, self._x, self._xf, learn, y, Phi)
        event = None
        if self._buf_event is not None:  # a block flushed at the restart found a change
            event, self._buf_event = self._buf_event, None
        if learn:
            event = self._learn(t, dt, y, Phi) or event
        self._just_started = False
        return self._step(t, learn, event)

    def _restart(self, t, dt) -> bool:
        """Decide whether this good sample starts a new run (start, after NaN, after a gap)."""
        lim = self.cfg.gap_factor * self.ts
        restart = dt is None or self._gap or dt <= 0 or dt > lim
        if self._t_seen is not None and t - self._t_seen > lim:
            self.dropped += max(0, int(round((t - self._t_seen) / self.ts)) - 1)
        if restart:
            ev = self._flush()  # the last block of the previous run
            if ev is not None:
                self._buf_event = ev
            if self._t_prev is not None:
                self.gaps += 1
                self.detector.hold_off()
            self._t_init = t
            self._gap = False
            self._just_started = True
        return restart

    def _step(self, t, learnt, event) -> EstimatorStep:
        return EstimatorStep(t=t, m_hat=self.m_hat, ci95=self.ci95, theta_hat=self.theta_hat.copy(),
                             excitation=self.excitation, updated=learnt, event=event)

    def _lam(self, dt: float) -> float:
        if self._T <= 0:
            return 1.0
        if dt != self._lam_cache[0]:
            self._lam_cache = (dt, math.exp(-dt / self._T))  # lambda = exp(-alpha h), eq. 34
        return self._lam_cache[1]

    def _learn(self, t: float, dt: float, y, Phi):
        """Queue one filtered sample; RLS learns from blocks of ``cfg.rls_block`` samples.

        y : (4,) N m filtered torque; Phi : (4, 17) filtered regressor.  Returns the event
        dict if this sample completed a block in which a load change was detected.
        """
        self._buf.append((t, dt, y, Phi))
        if len(self._buf) >= self._k:
            return self._flush()
        return None

    def _flush(self):
        """Learn from the queued samples (one block update); returns a detected event or None."""
        if not self._buf:
            return None
        ts = np.array([b[0] for b in self._buf])
        dts = np.array([b[1] for b in self._buf])
        Y = np.array([b[2] for b in self._buf])
        Ph = np.array([b[3] for b in self._buf])
        self._buf = []
        return self._learn_block(ts, dts, Y, Ph)

    def _learn_block(self, ts, dts, Y, Ph):
        """RLS, detection and interval statistics on a block of k filtered samples.

        The k samples' 4k rows enter one measurement update of eq. 34-35 (exactly the k
        sequential updates without forgetting between them), with the block's forgetting
        ``prod lambda(dt)`` applied before it.  Detection (eq. 37) looks at every sample's a
        priori residual against the estimate at the block's start; a detected change resets
        the payload's gain (eq. 38) before the block's data are learnt, so they move it at once.

        ts, dts : (k,) s; Y : (k, 4) N m; Ph : (k, 4, 17).  Returns the event dict or None.
        """
        events = self._learn_rows(ts, dts, *self.rows(Y, Ph))[1]
        return events[0] if events else None

    def rows(self, Y, Ph):
        """The weighted rows RLS learns from: torques minus the fixed parameters' part.

        Y : (k, 4) N m; Ph : (k, 4, 17).  Returns yE (k, 4), PhiE (k, 4, n), the payload
        column's squared norm g (k,) and the weighted fixed columns PhiX (k, 4, 17 - n).  Rows of joints inside the stiction band weigh
        ``rest_weight``: at rest a seal holds an unknown, history-dependent part of the load
        (static friction the model lacks).  One compiled loop when numba imports
        (:data:`weighted_rows`, the same arithmetic but for the order of the fixed part's sum).
        """
        cfg = self.cfg
        if HAVE_NUMBA:
            k, m, _ = Ph.shape
            yE, PhiE = np.empty((k, m)), np.empty((k, m, len(self.E)))
            g, PhiX = np.empty(k), np.empty((k, m, len(self.X)))
            weighted_rows(np.ascontiguousarray(Y, float), np.ascontiguousarray(Ph, float), self.w, self.E,
                          self.X, self._fixed, float(cfg.v_min), float(cfg.rest_weight), THETA.viscous.start,
                          yE, PhiE, g, PhiX)
            return yE, PhiE, g, PhiX
        w = self.w[None, :]
        if cfg.v_min > 0:
            w = w * np.where(np.abs(Ph[_VISCOUS]) >= cfg.v_min, 1.0, cfg.rest_weight)  # filtered qd
        yE = w * (Y - Ph[:, :, self.X] @ self._fixed)  # (k, 4)
        PhiE = Ph[:, :, self.E] * w[:, :, None]  # (k, 4, n)
        phi0 = PhiE[:, :, 0]
        return yE, PhiE, np.einsum("ki,ki->k", phi0, phi0), Ph[:, :, self.X] * w[:, :, None]

    def _learn_rows(self, ts, dts, yE, PhiE, g, PhiX, k=None):
        """RLS, detection and the interval (:meth:`_learn_block`) on consecutive blocks of
        ``k`` samples (one block of all of them by default), in :func:`learn_blocks`.

        ts, dts : (nb k,) s; yE, PhiE, g, PhiX : :meth:`rows` of these samples.  Returns the
        per-block state (nb, 4 + n): m_hat, m_lo, m_hi (kg), excitation, theta (n,), and the
        load-change events found (also appended to ``events``).
        """
        cfg = self.cfg
        rls = self.rls
        k = len(ts) if k is None else int(k)
        nb = len(ts) // k
        dts = np.ascontiguousarray(dts, float)
        lams = np.exp(-dts / self._T) if self._T > 0 else np.ones(len(dts))
        out = np.empty((nb, 4 + len(self.E)))
        ev_j = np.empty(nb, np.int64)
        ev_dm = np.empty(nb)
        ev_m = np.empty(nb)
        ds = self.detector.state
        det = np.array([ds.dm_f, ds.above, ds.quiet])
        sc = np.array([self._R00, self.last_dm, self.ci_tol_kg])
        kw = self.detector.kw
        learn_blocks(k, np.ascontiguousarray(yE, float), np.ascontiguousarray(PhiE, float),
                     np.ascontiguousarray(g, float), np.ascontiguousarray(PhiX, float), dts, lams,
                     rls.theta, rls.P, rls.P0, NO_BOUND if rls.bound is None else rls.bound,
                     NO_BOUND if rls.lo is None else rls.lo, NO_BOUND if rls.hi is None else rls.hi,
                     self._SX, det, self._st, sc, self.m_max, bool(cfg.detect), self._block,
                     kw["tau"], kw["threshold_kg"], kw["threshold_rel"], kw["hold"], kw["refractory"],
                     cfg.ci_floor_kg, cfg.ci_floor_rel, self.tol_X, out, ev_j, ev_dm, ev_m)
        ds.dm_f, ds.above, ds.quiet = float(det[0]), float(det[1]), float(det[2])
        self._R00, self.last_dm, self.ci_tol_kg = float(sc[0]), float(sc[1]), float(sc[2])
        rls.n_updates += nb
        self.n_updates += nb * k
        events = []
        for b in np.nonzero(ev_j >= 0)[0]:  # eq. 37
            events.append({"t": float(ts[b * k + ev_j[b]]), "kind": "load_change",
                           "residual_kg": float(ev_dm[b]), "m_before_kg": float(ev_m[b])})
        self.events.extend(events)
        if nb:
            last = out[-1]
            self.m_hat = float(last[0])
            self.ci95 = (float(last[1]), float(last[2]))
            self.excitation = float(last[3])
            self.theta_hat[self.E] = last[4:]
        return out, events

    @property
    def kappa(self) -> float:
        """The batch-means integrated autocorrelation time of the payload score (module notes)."""
        return float(self._st[5])

    def finish(self):
        """Learn from a partly filled block (at the end of a log); returns an event or None."""
        return self._flush()

    def summary_counts(self) -> dict:
        return {"skipped_samples": self.skipped, "dropped_samples": self.dropped, "gaps": self.gaps,
                "updates": self.n_updates}


# ---------------------------------------------------------------- whole logs


@dataclass(frozen=True)
class EstimationResult:
    """The estimator's output over a log.

    t : (N,) s; m_hat, m_lo, m_hi : (N,) kg; theta : (N, 17) in ``param_names`` order;
    excitation : (N,); events : list of dicts; stats : the ``estimate --json`` mapping;
    log : the input Log; param_names : the 17 names.
    """

    t: np.ndarray
    m_hat: np.ndarray
    m_lo: np.ndarray
    m_hi: np.ndarray
    theta: np.ndarray
    excitation: np.ndarray
    events: list
    stats: dict[str, Any]
    log: Any
    param_names: tuple[str, ...]
    learnt: np.ndarray | None = field(default=None, repr=False)

    # the ``estimate --json`` figures by name (``hydrolog.EstimateResult`` is this class)
    @property
    def mass_kg(self) -> float | None:
        """The payload estimate at the log's end, kg (None when the verdict is unusable)."""
        return self.stats["mass_kg"]

    @property
    def ci95_kg(self) -> tuple[float, float]:
        """Its 95 % interval (low, high), kg."""
        lo, hi = self.stats["ci95_kg"]
        return (lo, hi)

    @property
    def converged_at_s(self) -> float | None:
        """When the estimate settled (docs/design.md, "Figures"), s; None if it never did."""
        return self.stats["converged_at_s"]

    @property
    def segments(self) -> list[dict]:
        """One entry per constant-load stretch (t_start, t_end, mass_kg, ci95_kg, ...)."""
        return self.stats["segments"]

    @property
    def verdict(self) -> str | None:
        """Whether the estimate can be trusted (``ok``...; docs/verdicts.md)."""
        return self.stats.get("verdict")

    @property
    def warnings(self) -> list:
        """Why not, one entry per check that fired (docs/verdicts.md)."""
        return self.stats.get("warnings", [])

    def to_dict(self) -> dict[str, Any]:
        """The ``hydrolog estimate --json`` object."""
        return dict(self.stats)

    def to_frame(self) -> pd.DataFrame:
        """t, m_hat, m_lo, m_hi, theta_<name> for every parameter, excitation."""
        d = {"t": self.t, "m_hat": self.m_hat, "m_lo": self.m_lo, "m_hi": self.m_hi}
        d.update(zip(block_columns("theta", 4, self.param_names), self.theta.T))
        d["excitation"] = self.excitation
        return pd.DataFrame(d)

    def to_trace(self):
        """A Log with the input columns plus the estimator's (:func:`hydrolog.trace.trace_log`)."""
        return trace_log(self.log, self.to_frame().drop(columns="t"),
                         {"kind": "trace", "events": list(self.events),
                          "estimation": {k: v for k, v in self.stats.items() if k != "events"}})


def log_arrays(log):
    """t (N,), q, pa, pb (N, 4) of a log the estimator can use (LogReadError naming what is missing)."""
    log.require_estimation()
    t = log.t
    q = log.block("q")
    pa = log.block("pa")
    pb = log.block("pb")
    if q.shape[1] != 4:
        raise EstimationError(f"{log.meta.source or 'log'}: the estimator needs 4 joints, the log has {q.shape[1]}")
    return t, q, pa, pb


def run_per_sample(est: PayloadEstimator, t, q, pa, pb):
    """Feed every sample to ``est.update``; returns trace arrays (reference path)."""
    N = len(t)
    out = _alloc(N, est.param_names)
    for i in range(N):
        s = est.update(Sample(t=t[i], q=q[i], pa=pa[i], pb=pb[i], qref=q[i]))
        _record(out, i, est, s.updated)
    est.finish()
    if N:
        _record(out, N - 1, est, out["learnt"][N - 1])
    return out


def _alloc(N, param_names):
    """The estimator's trace columns (hydrolog.trace) for N samples: ``rec`` and a view of
    each block (``m_hat``, ``m_lo``, ``m_hi``, ``theta``, ``excitation``), and ``learnt``."""
    rec = TraceRecorder(ESTIMATE_BLOCKS, 4, param_names, capacity=N)
    out = {b: rec.block(b) for b in ESTIMATE_BLOCKS}
    out.update(rec=rec, learnt=np.zeros(N, bool))
    return out


def _record(out, i, est, learnt):
    out["rec"].put_estimate(out["rec"].row(i), est)
    out["learnt"][i] = learnt


def snap_steps(dt, ts: float):
    """Steps within 1e-9 of the nominal sample period ``ts`` become exactly ``ts`` (time stamps
    k * ts carry rounding of 1e-12 s over an hour), so that both paths use one filter
    coefficient set on a uniform time base; jittered steps are kept as they are."""
    return np.where(np.abs(np.asarray(dt, float) - ts) <= 1e-9 * ts, ts, dt)


def _runs(est: PayloadEstimator, t, good):
    """(start, stop) index pairs of the runs of good, evenly spaced samples."""
    N = len(t)
    if N == 0:
        return []
    lim = est.cfg.gap_factor * est.ts
    dt = np.diff(t)
    # a run continues from k-1 to k when both are good and the step is a normal one
    cont = np.zeros(N, bool)
    cont[1:] = good[1:] & good[:-1] & (dt > 0) & (dt <= lim)
    starts = np.nonzero(good & ~cont)[0]
    breaks = np.append(np.nonzero(~cont)[0], N)
    ends = breaks[np.searchsorted(breaks, starts, side="right")]  # first break after the start
    return [(int(i), int(j)) for i, j in zip(starts, ends)]


class _RunFilter:
    """1/(sigma s+1) over one run of samples fed piece by piece, from rest on its first sample.

    sigma : s; dts : (n - 1,) the run's (snapped) steps.  Uniform steps go through
    :func:`~hydrolog.estimation.filters.lowpass_piece` (lfilter's arithmetic) with its state
    carried from piece to piece, other runs through the exact step per sample
    (:data:`~hydrolog.estimation.filters.foh_steps`); either way the pieces give the numbers
    of the whole run at once.
    """

    def __init__(self, sigma: float, dts):
        self.sigma = sigma
        self.dts = np.ascontiguousarray(dts, float)
        self.uniform = len(dts) > 0 and bool(np.all(dts == dts[0]))
        self.coeffs = foh_coeffs(sigma, float(dts[0])) if self.uniform else None
        self.state = None  # lfilter's zf, or (y, x) of the last sample

    def __call__(self, x, k0: int):
        """Filter the run's samples k0..k0 + len(x) - 1 (x : (n, m))."""
        if self.uniform:
            zi = rest_state(self.coeffs, x[0]) if self.state is None else self.state
            y, self.state = lowpass_piece(x, self.coeffs, zi)
            return y
        x = np.ascontiguousarray(x, float)
        y = np.empty_like(x)
        if k0 == 0:  # at rest on the run's first sample
            y[0] = x[0]
            if len(x) > 1:
                foh_steps(x[1:], self.sigma, self.dts[:len(x) - 1], x[0], x[0], y[1:])
        else:
            yp, xp = self.state
            foh_steps(x, self.sigma, self.dts[k0 - 1:k0 - 1 + len(x)], yp, xp, y)
        self.state = (y[-1].copy(), x[-1].copy())
        return y


def good_samples(t, q, pa, pb):
    """(N,) bool: t, q, pa and pb all finite."""
    return (np.isfinite(t) & np.all(np.isfinite(q), 1) & np.all(np.isfinite(pa), 1)
            & np.all(np.isfinite(pb), 1))


#: samples per piece of the log path: bounds what the regressor holds at once (about 1.5 kB a
#: sample: channels, filtered channels, Phi) whatever the log's length
_PIECE = 8192


class Piece(NamedTuple):
    """Samples a..b-1 of one run of good samples: y (b - a, 4) N m filtered torque, Phi
    (b - a, 4, 17) filtered regressor (eq. 32), learnable (b - a,) bool (past the warm-up;
    never the run's first sample), mu (b - a, 4) m/rad the moment arms of eq. 2."""

    a: int
    b: int
    y: np.ndarray
    Phi: np.ndarray
    learnable: np.ndarray
    mu: np.ndarray


def run_pieces(est: PayloadEstimator, t, q, pa, pb, i: int, j: int, size: int | None = None):
    """Filtered torque and regressor of the run of good samples i..j-1, a piece at a time.

    Yields a :class:`Piece` for each of the consecutive pieces a..b-1 of at most ``size``
    samples.  The filters start at rest on the run's first
    sample and carry their state across pieces, the Coulomb sign its held value, so the
    numbers do not depend on ``size``.
    """
    cfg = est.cfg
    size = _PIECE if size is None else int(size)
    dts = snap_steps(np.diff(t[i:j]), est.ts)
    fv = _RunFilter(cfg.sigma_v, dts)
    fx = _RunFilter(cfg.sigma, dts)
    s_held = None
    for a in range(i, j, size):
        b = min(a + size, j)
        qq = q[a:b]
        mu = est.acts.mu(qq)
        tau = mu * est.acts.force(pa[a:b], pb[a:b])  # eq. 2 (ActuatorSet.torque)
        qtv = fv(np.hstack([qq, tau]), a - i)
        qd = (qq - qtv[:, :4]) / cfg.sigma_v  # velocity: s/(sigma_v s+1)[q] = d/dt q_v
        learnable = t[a:b] - t[i] >= cfg.warmup - 1e-12
        if a == i:
            qd[0] = 0.0
            learnable[0] = False
        x = raw_channels(qtv[:, :4], qd, qtv[:, 4:], est.bt, cfg.coulomb_eps, cfg.coulomb_hold, s_held)
        s_held = x[-1, 44:48].copy()
        xf = fx(x, a - i)
        y, Phi = filtered_regressor(x, xf, cfg.sigma)
        yield Piece(a, b, y, Phi, learnable, mu)


def log_pieces(est: PayloadEstimator, t, q, pa, pb, good=None, size: int | None = None):
    """:func:`run_pieces` of every run of good samples in turn (the log path's one pass)."""
    good = good_samples(t, q, pa, pb) if good is None else good
    for i, j in _runs(est, t, good):
        yield from run_pieces(est, t, q, pa, pb, i, j, size)


def log_regressors(est: PayloadEstimator, t, q, pa, pb):
    """Filtered torque and regressor of every sample, held whole (calibration, tests; the
    estimate itself goes piece by piece, :func:`run_vectorised`).

    Returns y : (N, 4) N m, Phi : (N, 4, 17), good : (N,) bool, start : (N,) bool (a run
    starts here: filters restart at rest), learnable : (N,) bool (past the warm-up).
    Rows that are not good hold NaN.
    """
    N = len(t)
    good = good_samples(t, q, pa, pb)
    y = np.full((N, 4), np.nan)
    Phi = np.full((N, 4, THETA.size), np.nan)
    start = np.zeros(N, bool)
    learnable = np.zeros(N, bool)
    for i, j in _runs(est, t, good):
        start[i] = True
        for pc in run_pieces(est, t, q, pa, pb, i, j):
            y[pc.a:pc.b], Phi[pc.a:pc.b], learnable[pc.a:pc.b] = pc.y, pc.Phi, pc.learnable
    return y, Phi, good, start, learnable


#: blocks learnt per call of the compiled loop at most (a piece holds fewer)
_CHUNK_BLOCKS = 512


class _Blocks:
    """Learnable samples of one run gathered into whole RLS blocks across pieces."""

    def __init__(self, est, out, changed):
        self.est, self.out, self.changed = est, out, changed
        self.idx = np.zeros(0, np.int64)
        self.y = np.zeros((0, 4))
        self.Phi = np.zeros((0, 4, THETA.size))

    def add(self, t, idx, y, Phi):
        """Learn from every whole block of the waiting samples plus these (idx : (n,) indices
        into t, y (n, 4), Phi (n, 4, 17)); the rest waits for the next piece."""
        est, out = self.est, self.out
        k = est._k
        if len(self.idx):
            idx = np.concatenate([self.idx, idx])
            y = np.concatenate([self.y, y])
            Phi = np.concatenate([self.Phi, Phi])
        full = len(idx) // k * k
        nE = len(est.E)
        for c0 in range(0, full, k * _CHUNK_BLOCKS):
            c1 = min(c0 + k * _CHUNK_BLOCKS, full)
            ii = idx[c0:c1]
            dts = snap_steps(t[ii] - t[ii - 1], est.ts)
            res, _ = est._learn_rows(t[ii], dts, *est.rows(y[c0:c1], Phi[c0:c1]), k=k)
            ends = ii[k - 1::k]
            out["m_hat"][ends] = res[:, 0]
            out["m_lo"][ends] = res[:, 1]
            out["m_hi"][ends] = res[:, 2]
            out["excitation"][ends] = res[:, 3]
            th = np.repeat(est.theta_hat[None], len(ends), 0)
            th[:, est.E] = res[:, 4:4 + nE]
            out["theta"][ends] = th
            self.changed[ends] = True
        self.idx, self.y, self.Phi = idx[full:], y[full:], Phi[full:]

    def leave(self, t):
        """At the run's end: a partial block waits for the next restart or the end, as per sample."""
        dts = snap_steps(t[self.idx] - t[self.idx - 1], self.est.ts)
        self.est._buf = [(float(t[m]), float(dts[n]), self.y[n], self.Phi[n]) for n, m in enumerate(self.idx)]


def run_vectorised(est: PayloadEstimator, t, q, pa, pb, size: int | None = None, good=None):
    """The same trace as :func:`run_per_sample`: filters and regressors computed per run of
    good samples, a piece of at most ``size`` samples at a time (:func:`run_pieces`), RLS
    stepping per block of samples.  Besides the trace, ``out["normal"]`` is the weighted
    normal matrix of all 17 columns over the learnt samples (:func:`batch.normal_matrix`).
    ``good`` : (N,) :func:`good_samples` if known."""
    N = len(t)
    out = _alloc(N, est.param_names)
    good = good_samples(t, q, pa, pb) if good is None else good
    for key in ("m_hat", "m_lo", "m_hi", "theta", "excitation"):
        out[key][:] = np.nan
    learnt = out["learnt"]
    changed = np.zeros(N, bool)
    H = np.zeros((THETA.size, THETA.size))

    def rec(i):
        _record(out, i, est, bool(learnt[i]))
        changed[i] = True

    prev_end = 0
    for i, j in _runs(est, t, good):
        bad = np.arange(prev_end, i)
        if len(bad):
            est.skipped += len(bad)
            est._gap = True
            fin = bad[np.isfinite(t[bad])]
            if len(fin):
                est._t_seen = float(t[fin[-1]])
        ti = float(t[i])
        est._restart(ti, None if est._t_prev is None else ti - est._t_prev)
        est._buf_event = None
        rec(i)
        blocks = _Blocks(est, out, changed)
        for pc in run_pieces(est, t, q, pa, pb, i, j, size):
            lrn = pc.learnable
            learnt[pc.a:pc.b] = lrn
            if lrn.any():
                normal_matrix(pc.Phi, lrn, est.w, H)
                blocks.add(t, np.nonzero(lrn)[0] + pc.a, pc.y[lrn], pc.Phi[lrn])
        if len(blocks.idx):
            blocks.leave(t)
        est._t_prev = float(t[j - 1])
        est._t_seen = float(t[j - 1])
        est._just_started = False
        prev_end = j
    bad = np.arange(prev_end, N)
    if len(bad):
        est.skipped += len(bad)
        est._gap = True
    est.finish()
    # the state only changes where it was recorded: carry it forward, the initial state before
    init = {"m_hat": est.theta0[THETA.payload], "m_lo": 0.0, "m_hi": est.m_max, "excitation": 0.0}
    idx = np.where(changed, np.arange(N), -1)
    np.maximum.accumulate(idx, out=idx)
    for r0 in range(0, N, _PIECE):  # in place, a piece at a time: row idx[r] <= r is a recorded one
        ix = idx[r0:r0 + _PIECE]
        for key in ("m_hat", "m_lo", "m_hi", "excitation", "theta"):
            a = out[key]
            a[r0:r0 + _PIECE] = np.where((ix >= 0).reshape((-1,) + (1,) * (a.ndim - 1)), a[np.maximum(ix, 0)],
                                         est.theta0 if key == "theta" else init[key])
    if N:
        _record(out, N - 1, est, bool(learnt[N - 1]))
    out["normal"] = H
    return out


def withheld(stats: dict) -> None:
    """Blank the figures of an unusable estimate in place: masses, intervals, convergence and
    errors become None (the verdict and its warnings say why)."""
    stats.update(mass_kg=None, ci95_kg=[None, None], converged_at_s=None)
    for seg in stats.get("segments") or []:
        seg.update(mass_kg=None, ci95_kg=[None, None], settled=False, convergence_s=None, settled_stats=None)
        for k in ("error_pct", "abs_error_pct", "error_kg"):
            if k in seg:
                seg[k] = None


def estimate_log(log, rig, config: EstimatorConfig | None = None,
                 vectorised: bool | None = None) -> EstimationResult:
    """Run the payload estimator over a whole log and compute the docs/design.md figures.

    Parameters
    ----------
    log : hydrolog.io.Log with t, q1..4, pa1..4, pb1..4 (and m_true for errors against truth)
    rig : hydrolog.rig.Rig (nominal or calibrated)
    config : EstimatorConfig or None (default settings)
    vectorised : override ``config.vectorised``

    Memory: the regressor is computed piece by piece (:func:`run_pieces`), twice (the
    model fit judges each constant-load stretch with the parameters held at its end, known
    after the first pass); what grows with the log is the per-sample trace only.

    Raises
    ------
    LogReadError naming the missing channels; EstimationError for a log it cannot use.
    """
    t, q, pa, pb = log_arrays(log)
    plaus = check_log(log, rig)  # before estimating: implausible samples are left out
    good = good_samples(t, q, pa, pb)
    rejected = int(np.sum(plaus.bad & good))
    good &= ~plaus.bad
    qe = q
    if plaus.bad.any():
        qe = q.copy()
        qe[plaus.bad] = np.nan  # the estimator skips these and restarts its filters after them
    est = PayloadEstimator(rig, config)
    vec = est.cfg.vectorised if vectorised is None else vectorised
    t0 = time.perf_counter()
    if vec:
        out = run_vectorised(est, t, qe, pa, pb, good=good)
    else:
        out = run_per_sample(est, t, qe, pa, pb)
    # the model fit's second pass over the regressor is the estimator's work too: timed with it
    fit = model_fit(est, t, log_pieces(est, t, qe, pa, pb, good), out["theta"], out["learnt"], est.events)
    wall = max(time.perf_counter() - t0, 1e-9)
    m_true = log.frame["m_true"].to_numpy(float) if "m_true" in log.frame.columns else None
    stats = estimate_summary(t, out["m_hat"], out["m_lo"], out["m_hi"], m_true, est.events)
    n = len(t)
    dur = float(t[-1] - t[0]) if n > 1 else 0.0
    counts = est.summary_counts()
    counts["skipped_samples"] -= rejected
    stats.update({
        "samples_per_s": n / wall,
        "log_seconds_per_s": dur / wall,
        "samples": n,
        **counts,
        "rejected_samples": rejected,
        "estimate": est.cfg.estimate,
        "config": est.cfg.name,
        "rig": rig.name,
        "rig_source": rig.source,
        "rig_calibrated": bool(rig.calibration),
        "ci95_tolerance_kg": est.ci_tol_kg,
        "theta_final": {nm: float(v) for nm, v in zip(est.param_names, out["theta"][-1])},
    })
    if vec:  # over the whole log (the per-sample path reports its own, per sample)
        ex = excitation_report(out["normal"], int(np.sum(out["learnt"])), est)
        stats["excitation"] = ex["payload_excitation"]
        stats["excitation_detail"] = ex
    else:
        stats["excitation"] = float(out["excitation"][-1])
    stats["events"] = list(est.events)
    stats["model_fit"] = fit or None
    stats["payload_max_kg"] = est.m_max  # eq. 36's upper bound, the verdict's "payload_bound"
    verdict, findings = judge(plaus, stats, fit, rig)
    stats["verdict"] = verdict
    if verdict == "unusable":  # no figure from it, and nothing "converged" (docs/verdicts.md)
        withheld(stats)
    stats["warnings"] = [f.message for f in findings]
    stats["findings"] = [f.to_dict() for f in findings]
    return EstimationResult(t=t, m_hat=out["m_hat"], m_lo=out["m_lo"], m_hi=out["m_hi"],
                            theta=out["theta"], excitation=out["excitation"], events=list(est.events),
                            stats=stats, log=log, param_names=est.param_names, learnt=out["learnt"])
