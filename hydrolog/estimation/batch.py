"""Offline batch least squares on the same filtered regressors as RLS (the reference), the
excitation figure, and the identification behind ``hydrolog calibrate``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hydrolog.errors import EstimationError
from hydrolog.model.kernel import THETA


def batch_ls(Phi, y, theta0=None, P0=None):
    """Least squares ``min |y - Phi theta|^2 (+ (theta - theta0)^T P0^-1 (theta - theta0))``.

    Parameters
    ----------
    Phi : ndarray, shape (K, m, n) or (M, n), weighted regressor rows
    y : ndarray, shape (K, m) or (M,), weighted torques
    theta0 : (n,), P0 : (n,) optional prior (the initial state of RLS: with it the batch
        solution equals RLS without forgetting exactly)

    Returns
    -------
    theta : (n,); cov : (n, n) = s^2 (A^T A)^-1 (naive, white residuals); s2 : residual variance
    """
    A = np.asarray(Phi, float).reshape(-1, np.shape(Phi)[-1])
    b = np.asarray(y, float).reshape(-1)
    ok = np.all(np.isfinite(A), 1) & np.isfinite(b)
    A, b = A[ok], b[ok]
    n = A.shape[1]
    if A.shape[0] < n:
        raise EstimationError(f"batch least squares needs at least {n} rows, got {A.shape[0]}")
    H = A.T @ A
    g = A.T @ b
    if theta0 is not None:
        Pinv = 1.0 / np.asarray(P0, float)
        H = H + np.diag(Pinv)
        g = g + Pinv * np.asarray(theta0, float)
    theta = np.linalg.solve(H, g)
    r = b - A @ theta
    dof = max(A.shape[0] - n, 1)
    s2 = float(r @ r) / dof
    return theta, s2 * np.linalg.inv(H), s2


def vif(A, j: int = 0) -> float:
    """Variance inflation of column ``j`` of ``A`` (M, n) against the others (uncentred):
    ``(A^T A)_jj [(A^T A)^-1]_jj``.  1 = orthogonal; large = collinear."""
    H = A.T @ A
    try:
        Hi = np.linalg.inv(H)
    except np.linalg.LinAlgError:
        return float("inf")
    return float(H[j, j] * Hi[j, j])


def _vif_sub(H, cols) -> float:
    """VIF of the first of ``cols`` from the normal matrix H (17, 17) restricted to cols."""
    Hs = H[np.ix_(cols, cols)]
    try:
        Hi = np.linalg.inv(Hs)
    except np.linalg.LinAlgError:
        return float("inf")
    return float(Hs[0, 0] * Hi[0, 0])


def excitation_report(y, Phi, learnt, est) -> dict:
    """How well the log excites the payload against what is estimated, over the learnt samples.

    ``payload_excitation`` = 1 / VIF of the payload column against the other estimated columns
    (weighted rows, whole log).  Also the VIF if constant offsets were estimated too and if
    everything of eq. 6 were, and a sentence for the user.
    """
    from hydrolog.estimation.estimator import GROUPS

    mask = np.asarray(learnt, bool)
    if mask.sum() < 20:
        return {"payload_excitation": 0.0, "vif": None, "vif_with_offsets": None, "vif_all": None,
                "message": "too few usable samples to judge the excitation"}
    A = Phi[mask] * est.w[None, :, None]  # (K, 4, 17)
    H = np.einsum("kin,kim->nm", A, A)  # the weighted normal matrix of all 17 columns
    E = [int(i) for i in est.E]
    v = _vif_sub(H, E)
    v2 = _vif_sub(H, sorted(set(E) | set(GROUPS["off"])))
    v3 = _vif_sub(H, list(range(THETA.size)))
    exc = 1.0 / v if np.isfinite(v) and v > 0 else 0.0
    if exc < 0.1:
        msg = (f"poor: the payload is nearly collinear with the other estimated parameters "
               f"(variance inflation {v:.0f}); the estimate may wander; add motion through "
               f"different poses and speeds")
    elif v2 > 10 * max(v, 1.0):
        msg = (f"good for the chosen parameters (VIF {v:.1f}); estimating constant torque offsets "
               f"too would inflate the payload's variance {v2:.0f}-fold (offset vs payload gravity "
               f"collinearity over this motion), so take offsets from a calibrated rig file")
    else:
        msg = f"good (variance inflation {v:.1f})"
    return {"payload_excitation": exc, "vif": v, "vif_with_offsets": v2, "vif_all": v3,
            "message": msg}


def hac_payload_variance(A, r, Hinv, lags: int) -> float:
    """Newey-West (Bartlett) variance of the payload's LS estimate for autocorrelated residuals.

    A : (K, m, n) weighted rows per sample; r : (K, m) residuals; Hinv : (n, n) = (A^T A)^-1.
    """
    s = np.einsum("kin,ki->kn", A, r) @ Hinv[:, 0]  # per-sample influence on theta_0
    s = s - s.mean()
    K = len(s)
    v = float(s @ s)
    for L in range(1, min(lags, K - 1) + 1):
        v += 2.0 * (1.0 - L / (lags + 1)) * float(s[L:] @ s[:-L])
    return v


def calibrate(log, rig, config=None, offsets: bool = False):
    """Identify link masses, friction and offsets from an empty-arm log (m_t = 0).

    Batch least squares with bounds (scipy.optimize.lsq_linear, BVLS) on the filtered
    regressors of the estimator (same filters, same weights): link masses within [0.5, 2] x
    the starting rig's, friction >= 0, and with ``offsets=True`` the constant torque offsets
    too.  Offsets are off by default: over point-to-point motion they are nearly collinear
    with the links' gravity torques (as with the payload's, docs/design.md), and identifying them
    made the calibrated rig transfer worse to other trajectories on the simulated lab rig
    (load_switch, 2.5 kg: 2.31 kg with offsets, 2.37 kg without).

    Returns
    -------
    rig_out : Rig with the identified link masses, friction (Coulomb, viscous) and offsets
    report : dict with the nominal and identified values, the residual RMS per joint (N m),
        the number of samples, and the payload mass that the log itself suggests (should be 0)
    """
    from scipy.optimize import lsq_linear

    from hydrolog.estimation.estimator import PayloadEstimator, _log_arrays, log_regressors
    from hydrolog.plausibility import check_log

    t, q, pa, pb = _log_arrays(log)
    plaus = check_log(log, rig)  # the same checks as an estimate's (docs/verdicts.md)
    hard = [f for f in plaus.findings if f.level == "unusable"]
    if hard:
        raise EstimationError(f"{log.meta.source or 'log'}: cannot calibrate from this log: {hard[0].message}")
    if plaus.bad.any():
        q = q.copy()
        q[plaus.bad] = np.nan  # implausible samples are left out, as in an estimate
    if "m_true" in log.frame.columns:
        mt = log.frame["m_true"].to_numpy(float)
        if np.nanmax(np.abs(mt)) > 0:
            raise EstimationError(f"{log.meta.source or 'log'}: calibrate needs an empty-arm log, "
                                  f"but m_true reaches {np.nanmax(mt):g} kg")
    est = PayloadEstimator(rig, config)
    y, Phi, good, start, learnable = log_regressors(est, t, q, pa, pb)
    if learnable.sum() < 200:
        raise EstimationError(f"{log.meta.source or 'log'}: only {int(learnable.sum())} usable "
                              f"samples; calibration needs a longer empty-arm run")
    L = THETA
    cols = [i for i in range(L.size) if i != L.payload]  # everything but the payload (m_t = 0)
    w = np.broadcast_to(est.w, (int(learnable.sum()), 4))
    if est.cfg.v_min > 0:  # the same rows as the estimator: slow joints' rows left out
        w = np.where(np.abs(Phi[learnable][(slice(None),) + L.diagonal(L.viscous)]) >= est.cfg.v_min,
                     w, w * est.cfg.rest_weight)
    A = (Phi[learnable][:, :, cols] * w[:, :, None]).reshape(-1, len(cols))
    b = (y[learnable] * w).reshape(-1)
    nom = rig.arm.theta(0.0)
    # link masses within [0.5, 2] x the rig file (a link the log barely excites, such as the
    # turret seen only by the slew joint, must not be identified as 0 kg); friction >= 0
    lo_f = np.full(L.size, -np.inf)
    hi_f = np.full(L.size, np.inf)
    lo_f[L.link_masses], hi_f[L.link_masses] = 0.5 * nom[L.link_masses], 2.0 * nom[L.link_masses]
    lo_f[L.coulomb] = lo_f[L.viscous] = 0.0
    if not offsets:  # keep the rig file's offsets: identify masses and friction only
        lo_f[L.offsets], hi_f[L.offsets] = nom[L.offsets] - 1e-12, nom[L.offsets] + 1e-12
    lo, hi, nominal = lo_f[cols], hi_f[cols], nom[cols]
    # scale columns so the solver sees comparable magnitudes
    sc = np.linalg.norm(A, axis=0)
    sc[sc == 0] = 1.0
    res = lsq_linear(A / sc, b, bounds=(lo * sc, hi * sc), method="bvls")
    theta = res.x / sc
    free = hi > lo + 1e-9
    theta[~free] = nominal[~free]  # kept: exactly the starting rig file's values
    r = (b - A @ theta).reshape(-1, 4) / np.where(w > 0, w, np.inf)
    names = [rig.arm.param_names[i] for i in cols]
    th = np.zeros(L.size)
    th[cols] = theta
    joints = []
    for i, j in enumerate(rig.joints):
        link = dataclasses.replace(j.link, mass=float(th[L.link_masses][i]))
        fr = dataclasses.replace(j.friction, coulomb=float(th[L.coulomb][i]), viscous=float(th[L.viscous][i]),
                                 offset=float(th[L.offsets][i]))
        joints.append(dataclasses.replace(j, link=link, friction=fr))
    src = str(log.meta.source or "a log")
    rig_out = dataclasses.replace(rig, joints=tuple(joints), calibration=src)
    # a value on its bound was not told by this log (e.g. a light link's gravity under seal friction)

    def near(bound):
        return np.isfinite(bound) & (np.abs(theta - bound) <= 1e-9 * np.maximum(1.0, np.abs(bound)))

    on_bound = free & (near(lo) | near(hi))
    # standard errors of the values the log determined (inside their bounds), s^2 (A^T A)^-1
    inner = free & ~on_bound
    se = np.full(len(theta), np.nan)
    if inner.any():
        Ai = A[:, inner]
        dof = max(A.shape[0] - int(inner.sum()), 1)
        s2 = float(np.sum((b - A @ theta) ** 2)) / dof
        try:
            se[inner] = np.sqrt(np.diag(np.linalg.inv(Ai.T @ Ai)) * s2)
        except np.linalg.LinAlgError:
            pass
    status = {}
    for k, nm in enumerate(names):
        if not free[k]:
            status[nm] = "kept"  # not identified: the starting rig file's value
        elif on_bound[k]:
            status[nm] = "at_bound"
        elif np.isfinite(se[k]) and se[k] > 0.5 * max(abs(theta[k]), 1e-12):
            status[nm] = "poorly_determined"
        else:
            status[nm] = "determined"
    from hydrolog.estimation.verdict import fit_allowance, fit_figures

    rms = np.sqrt(np.mean(r**2, 0))
    fit = fit_figures(rms, fit_allowance(est, q[learnable]))
    report = {"identified": dict(zip(names, map(float, theta))),
              "at_bound": [nm for nm, hit in zip(names, on_bound) if hit],
              "status": status,
              "standard_error": {nm: (float(v) if np.isfinite(v) else None) for nm, v in zip(names, se)},
              "nominal": dict(zip(names, map(float, nominal))),
              "residual_rms_Nm": [float(v) for v in rms],
              "model_fit": fit,
              "samples": int(learnable.sum()), "log": str(log.meta.source or ""),
              "findings": [f.to_dict() for f in plaus.findings]}
    return rig_out, report


#: parameter name prefix -> (joint sub-table, key) in the rig file
_RIG_KEYS = {"m": ("link", "mass"), "Fc": ("friction", "coulomb"), "Fv": ("friction", "viscous"),
             "off": ("friction", "offset")}


def calibration_notes(report: dict) -> dict[str, str]:
    """Comments for :func:`hydrolog.rig.rig_to_toml`: what the log told of each identified value."""
    notes = {}
    for nm, st in report["status"].items():
        prefix, i = nm.rsplit("_", 1)
        table, key = _RIG_KEYS[prefix]
        se = report["standard_error"].get(nm)
        text = {"determined": "determined by the log" + (f" (+- {se:.3g})" if se else ""),
                "poorly_determined": "poorly determined by the log" + (f" (+- {se:.3g})" if se else ""),
                "at_bound": "NOT determined: the fit left it at its bound",
                "kept": "NOT identified: the starting rig file's value"}[st]
        notes[f"joints[{int(i) - 1}].{table}.{key}"] = text
    return notes
