"""The verdict on an estimate: ``ok``, ``doubtful`` or ``unusable``, with one sentence per warning.

What fires (docs/verdicts.md has the table):

- everything :func:`hydrolog.io.plausibility.check_log` found before estimating;
- no update: the estimator learnt from no sample (``unusable``);
- the model does not fit (:func:`model_fit`): a joint's torque residual, measured
  ``mu (pa A_a - pb A_b)`` minus the model with the estimated parameters, beyond
  :data:`FIT_FACTOR` times what the rig file's sensor noise and tolerances allow
  (``doubtful``: the rig file does not describe this machine);
- poor excitation (the payload nearly collinear with the other estimated parameters);
- the last constant-load stretch never settled.

``ok`` means none of these fired.
"""

from __future__ import annotations

import math

import numpy as np

from hydrolog.estimation.filters import lowpass_array
from hydrolog.io.plausibility import Finding, worst_level

#: a joint's residual RMS above this multiple of its allowance (an RMS, one sigma) does not fit
FIT_FACTOR = 3.0
#: excitation (1 / variance inflation of the payload) below this is poor
POOR_EXCITATION = 0.1


def noise_gain(sigmas, ts: float, n: int = 4000) -> float:
    """Variance gain of white noise through the cascade of first-order filters ``1/(sigma s+1)``
    (eq. 31) at the sample step ``ts``: the sum of the squared impulse response."""
    x = np.zeros(n)
    x[0] = 1.0
    for s in sigmas:
        x = lowpass_array(x, float(s), float(ts), x0=0.0)
    return float(np.sum(x**2))


def fit_allowance(est, q=None, *, mu_ms=None, tol_ms=None) -> np.ndarray:
    """What each joint's filtered torque residual may be (RMS, N m, shape (4,)) on a rig that
    its file describes.

    In quadrature: the pressure sensors' noise and resolution through ``mu sqrt(A_a^2 + A_b^2)``
    and the filters (eq. 31); the rig file's friction tolerance on its Coulomb friction (the
    friction model's own inexactness, estimated or not); and, for an uncalibrated file, the
    tolerances of the parameters taken from it (link masses, offsets) through their columns.

    q : (K, 4) rad of the samples judged, or mu_ms : (4,) the mean of mu(q)^2 over them (m^2);
    tol_ms : (4,) the mean over them of ``sum_i (Phi_X,i h_i)^2`` (N^2 m^2, :func:`tolerance_sq`;
    None: every parameter but the geometry was identified from this log, as in calibration).
    """
    rig = est.rig
    s = rig.sensors
    acts = est.acts
    sig_p = math.sqrt(s.pressure_noise**2 + s.pressure_step**2 / 12.0)
    if mu_ms is None:
        mu_ms = np.mean(acts.mu(q) ** 2, axis=0)  # (K, 4), elementwise over the leading axis
    arm = np.sqrt(mu_ms) * np.sqrt(acts.area_a**2 + acts.area_b**2)
    gain = noise_gain((est.cfg.sigma_v, est.cfg.sigma), est.ts)
    var = (arm * sig_p) ** 2 * gain
    fc = np.array([j.friction.coulomb for j in rig.joints])
    var = var + (rig.tolerances.friction * fc) ** 2
    if tol_ms is not None:
        var = var + tol_ms / 3.0  # uniform within +-h
    return np.sqrt(var)


def has_tolerances(est) -> bool:
    """Whether a parameter taken from the rig file has a tolerance (not after calibration)."""
    return bool(len(est.X) and est.tol_X.any())


def tolerance_sq(est, Phi) -> np.ndarray | None:
    """``sum_i (Phi_X,i h_i)^2`` per sample and joint, shape (K, 4) (N^2 m^2), from the
    unweighted regressor Phi (K, 4, 17) and the fixed parameters' half-widths ``est.tol_X``;
    None when nothing fixed has a tolerance (a calibrated rig file)."""
    if not has_tolerances(est):
        return None
    sq = Phi[:, :, est.X] * est.tol_X
    sq *= sq
    return np.sum(sq, axis=-1)


def model_fit(est, t, pieces, theta, use, events) -> dict:
    """Torque residual per joint against its allowance.

    Each constant-load stretch (between load-change events) is judged with the parameters
    the estimator held at its end; samples are those RLS learnt from (``use``).

    t : (N,) s; pieces : the log's filtered torque, regressor and moment arms piece by piece
    (:class:`hydrolog.estimation.estimator.Piece` from ``log_pieces``; samples in no piece are
    not judged);
    theta : (N, 17); use : (N,) bool; events : dicts with ``t``.  Returns residual_rms_Nm,
    allowance_rms_Nm, ratio (4 lists), worst_joint (1-based) and fits (bool), or {} with too
    few samples.
    """
    N = len(t)
    cuts = np.array([0] + [int(np.searchsorted(t, float(e["t"]))) for e in events] + [N])
    ss = np.zeros(4)  # residual sum of squares
    nr = np.zeros(4)  # finite residuals
    mu2 = np.zeros(4)
    tol = np.zeros(4)
    n = 0
    for pc in pieces:
        a, b, y, Phi = pc.a, pc.b, pc.y, pc.Phi
        u = np.asarray(use[a:b], bool) & np.all(np.isfinite(y), 1)
        if not u.any():
            continue
        # stretch s holds samples cuts[s]..cuts[s+1]-1 and is judged with theta[cuts[s+1] - 1]
        stretch = np.searchsorted(cuts, np.arange(a, b), side="right") - 1
        for sg in np.unique(stretch[u]):
            m = u & (stretch == sg)
            r = y[m] - Phi[m] @ theta[cuts[sg + 1] - 1]
            ss += np.nansum(r**2, axis=0)
            nr += np.sum(np.isfinite(r), axis=0)
        n += int(u.sum())
        mu2 += np.sum(pc.mu[u] ** 2, axis=0)
        sq = tolerance_sq(est, Phi[u])
        if sq is not None:
            tol += np.sum(sq, axis=0)
    if n < 20:
        return {}
    rms = np.sqrt(ss / nr)
    tol_ms = tol / n if has_tolerances(est) else None
    return fit_figures(rms, fit_allowance(est, mu_ms=mu2 / n, tol_ms=tol_ms))


def fit_figures(rms, allow) -> dict:
    """The model-fit mapping from residual and allowance RMS per joint (N m)."""
    rms, allow = np.asarray(rms, float), np.asarray(allow, float)
    ratio = rms / allow
    return {"residual_rms_Nm": rms.tolist(), "allowance_rms_Nm": allow.tolist(), "ratio": ratio.tolist(),
            "worst_joint": int(np.argmax(ratio)) + 1, "fits": bool(np.all(ratio <= FIT_FACTOR)),
            "factor": FIT_FACTOR}


def misfit_text(fit: dict, rig) -> str:
    """'j4 24.6 N m (allowed 3.2)' for every joint beyond the allowance."""
    return "; ".join(f"{rig.joints[i].name} {fit['residual_rms_Nm'][i]:.3g} N m RMS (allowed "
                     f"{fit['allowance_rms_Nm'][i]:.3g} x {fit['factor']:g})"
                     for i in range(len(fit["ratio"])) if fit["ratio"][i] > fit["factor"])


def fit_finding(fit: dict, rig) -> Finding | None:
    """A ``doubtful`` finding naming the worst joint when the model does not fit, else None."""
    if not fit or fit["fits"]:
        return None
    k = fit["worst_joint"] - 1
    name = rig.joints[k].name
    return Finding("model_fit", "doubtful",
                   f"the rig file does not describe this machine: joint {name}'s torque residual is "
                   f"{fit['residual_rms_Nm'][k]:.3g} N m RMS, {fit['ratio'][k]:.1f} x what its noise and tolerances "
                   f"allow ({misfit_text(fit, rig)}); use the rig file of this machine, or calibrate it on an "
                   f"empty-arm run (hydrolog calibrate)", (f"q{k + 1}",))


#: an estimate within this share of payload_max is on eq. 36's bound (the projection clips it there)
BOUND_SHARE = 1e-3


def judge(plaus, stats: dict, fit: dict, rig) -> tuple[str, list[Finding]]:
    """The verdict and every finding (plausibility first, then the estimate's own)."""
    findings = list(plaus.findings)
    unusable = any(f.level == "unusable" for f in findings)
    if stats.get("updates", 0) == 0 and not unusable:
        findings.append(Finding("updates", "unusable",
                                f"the estimator learnt from none of the {stats.get('samples', 0)} samples "
                                f"({stats.get('skipped_samples', 0)} with NaN, {stats.get('rejected_samples', 0)} "
                                f"implausible, {stats.get('gaps', 0)} gaps): the log is too short or broken; "
                                f"record a longer run"))
    if any(f.level == "unusable" for f in findings):
        return "unusable", findings
    ff = fit_finding(fit, rig)
    if ff is not None:
        findings.append(ff)
    exc = stats.get("excitation")
    if exc is not None and exc < POOR_EXCITATION:
        msg = (stats.get("excitation_detail") or {}).get("message") or "poor"
        findings.append(Finding("excitation", "doubtful",
                                f"the motion hardly tells the payload apart from the other parameters "
                                f"(excitation {exc:.3f}, {msg})"))
    m, m_max = stats.get("mass_kg"), stats.get("payload_max_kg")
    if m is not None and m_max and np.isfinite(m) and m >= m_max * (1.0 - BOUND_SHARE):
        findings.append(Finding("payload_bound", "doubtful",
                                f"the estimate sits at the payload's upper bound, {m_max:g} kg (eq. 36's "
                                f"projection: the rig file's payload_max or the estimator config's): the payload "
                                f"may be heavier; raise payload_max if it can be"))
    segs = stats.get("segments") or []
    if segs and not segs[-1].get("settled"):
        s = segs[-1]
        basis = "its true mass" if s.get("convergence_basis") == "m_true" else "its final value"
        findings.append(Finding("settling", "doubtful",
                                f"the estimate of the last stretch ({s['t_start_s']:.1f}-{s['t_end_s']:.1f} s) never "
                                f"stayed within 5 % of {basis}: it was still moving at the end; record a longer "
                                f"run or one with more motion"))
    return worst_level(f.level for f in findings), findings
