"""The identification behind ``hydrolog calibrate``: link masses, friction and offsets from an
empty-arm log, by bounded least squares on the estimator's own filtered regressors
(:func:`hydrolog.estimation.estimator.log_regressors`) and the verdict's model-fit figures; and,
where the log has the valve commands, the valves' flow gains and the spools' overlap
(:mod:`hydrolog.estimation.valves`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hydrolog.errors import EstimationError
from hydrolog.estimation.batch import residual_scale
from hydrolog.estimation.estimator import PayloadEstimator, log_arrays, log_regressors
from hydrolog.estimation.valves import fit_valve_gains, with_valve_gains
from hydrolog.estimation.verdict import fit_allowance, fit_figures
from hydrolog.io.log import joint_columns
from hydrolog.io.plausibility import check_log
from hydrolog.model.kernel import THETA


def calibrate(log, rig, config=None, offsets: bool = False):
    """Identify link masses, friction and offsets from an empty-arm log (m_t = 0).

    Batch least squares with bounds (scipy.optimize.lsq_linear, BVLS) on the filtered
    regressors of the estimator (same filters, same weights): link masses within [0.5, 2] x
    the starting rig's, friction >= 0, and with ``offsets=True`` the constant torque offsets
    too.  The rig file's own ``[tolerances]`` are the prior (a maximum a posteriori fit): each
    link mass N(file, (link_mass x file)^2), each Coulomb and viscous coefficient
    N(file, (friction x file)^2), weighed against the log's rows at their residual variance
    times its integrated autocorrelation time (batch means over ``ci_block``, as the
    estimator's interval).  Over point-to-point moves the links' gravity columns are nearly
    collinear along the chain (m_2 down, m_3 up, m_4 down leaves every joint's torque nearly
    as it was), and the log alone moved the lab rig's masses by 50 % along that direction, to
    their bounds, from a machine within 10 % of its file (docs/verdicts.md, "`hydrolog
    calibrate`").  Offsets are off by default: over point-to-point motion they are nearly collinear
    with the links' gravity torques (as with the payload's, docs/design.md), and identifying them
    made the calibrated rig transfer worse to other trajectories on the simulated lab rig
    (load_switch, 2.5 kg: 2.31 kg with offsets, 2.37 kg without).  Where the log has the valve
    commands (u1..u4), each valve's flow gain and the spools' overlap are identified from the
    chambers' flows (:func:`hydrolog.estimation.valves.fit_valve_gains`), the file's
    ``tolerances.valve_flow`` and ``valve_deadband`` their priors.

    Returns
    -------
    rig_out : Rig with the identified link masses, friction (Coulomb, viscous) and offsets, and
        the valves' rated flows and ``hydraulics.valve_deadband`` where the log told them
    report : dict with the nominal and identified values, each value's status and posterior standard
        error, the prior's standard deviation (``prior_sd``), the log-alone fit (``log_alone``), the
        residual RMS per joint (N m), the model-fit figures, the number of samples, and ``valves``
        (fit_valve_gains' dict, or ``status`` None and the ``reason`` they were kept)
    """
    t, q, pa, pb = log_arrays(log)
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
    free = hi > lo + 1e-9
    theta_log = _bvls(A, b, lo, hi)  # the log alone
    # the prior: the rig file's values, spread by its own tolerances (nothing where the file gives none)
    tol = rig.tolerances
    sd_f = np.full(L.size, np.inf)
    sd_f[L.link_masses] = tol.link_mass * np.abs(nom[L.link_masses])
    sd_f[L.coulomb] = tol.friction * np.abs(nom[L.coulomb])
    sd_f[L.viscous] = tol.friction * np.abs(nom[L.viscous])
    sd = sd_f[cols]
    prior = free & np.isfinite(sd) & (sd > 0)
    # a row's variance: the log-alone fit's residual variance times its autocorrelation time
    s2 = float(residual_scale((b - A @ theta_log).reshape(-1, 4), est._block))  # the interval's ci_block
    if prior.any() and s2 > 0:
        k = np.sqrt(s2)
        Aa = np.vstack([A / k, np.eye(len(cols))[prior] / sd[prior, None]])
        ba = np.concatenate([b / k, nominal[prior] / sd[prior]])
    else:
        Aa, ba = A, b
    theta = _bvls(Aa, ba, lo, hi)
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
    valves = _valves(log, rig, t, q, pa, pb)
    if valves["status"] is not None:
        rig_out = with_valve_gains(rig_out, valves["kq"])
        if valves["overlap"]["status"] in ("determined", "poorly_determined"):
            rig_out = dataclasses.replace(rig_out, hydraulics=dataclasses.replace(
                rig_out.hydraulics, valve_deadband=float(valves["overlap"]["value"])))
    # a value on its bound was not told by this log (e.g. a light link's gravity under seal friction)

    def near(bound):
        return np.isfinite(bound) & (np.abs(theta - bound) <= 1e-9 * np.maximum(1.0, np.abs(bound)))

    on_bound = free & (near(lo) | near(hi))
    # standard errors of the values inside their bounds: the posterior's, (A^T A / s^2 + diag(1/sd^2))^-1,
    # with s^2 the rows' variance times their autocorrelation time (counted as white: ~4x smaller errors)
    inner = free & ~on_bound
    se = np.full(len(theta), np.nan)
    if inner.any() and s2 > 0:
        Ai = A[:, inner]
        precision = np.where(prior, 1.0 / np.where(prior, sd, 1.0) ** 2, 0.0)  # the prior's, 0 where none
        info = Ai.T @ Ai / s2 + np.diag(precision[inner])
        try:
            se[inner] = np.sqrt(np.diag(np.linalg.inv(info)))
        except np.linalg.LinAlgError:
            pass
    status = {}
    for k, nm in enumerate(names):
        if not free[k]:
            status[nm] = "kept"  # not identified: the starting rig file's value
        elif on_bound[k]:
            status[nm] = "at_bound"
        elif np.isfinite(se[k]) and se[k] > 0.5 * (sd[k] if prior[k] else max(abs(theta[k]), 1e-12)):
            status[nm] = "poorly_determined"  # the log did not halve the file's uncertainty
        else:
            status[nm] = "determined"
    rms = np.sqrt(np.mean(r**2, 0))
    fit = fit_figures(rms, fit_allowance(est, q[learnable]))
    report = {"identified": dict(zip(names, map(float, theta))),
              "at_bound": [nm for nm, hit in zip(names, on_bound) if hit],
              "status": status,
              "standard_error": {nm: (float(v) if np.isfinite(v) else None) for nm, v in zip(names, se)},
              "nominal": dict(zip(names, map(float, nominal))),
              "prior_sd": {nm: (float(v) if p else None) for nm, v, p in zip(names, sd, prior)},
              "log_alone": dict(zip(names, map(float, np.where(free, theta_log, nominal)))),
              "row_sd_autocorrelated": float(np.sqrt(s2)),
              "residual_rms_Nm": [float(v) for v in rms],
              "model_fit": fit,
              "samples": int(learnable.sum()), "log": str(log.meta.source or ""),
              "valves": valves,
              "findings": [f.to_dict() for f in plaus.findings]}
    return rig_out, report


def _valves(log, rig, t, q, pa, pb) -> dict:
    """The valves' flow gains (hydrolog.estimation.valves) where the log has the valve commands;
    else ``status`` None and ``reason`` why they were kept."""
    cols = joint_columns("u", rig.n)
    u = log.frame[cols].to_numpy(float) if log.has(*cols) else None
    if u is None or not np.isfinite(u).any():
        return {"status": None, "reason": "the log has no valve commands (u1..u4): the valves' flow gains "
                                          "are kept from the rig file"}
    ps = log.frame["ps"].to_numpy(float) if log.has("ps") else np.full(len(t), np.nan)
    return fit_valve_gains(t, q, pa, pb, ps, u, rig)


def _bvls(A, b, lo, hi) -> np.ndarray:
    """Bounded least squares (scipy.optimize.lsq_linear, BVLS) of ``A x = b`` with ``lo <= x <= hi``,
    the columns scaled to unit norm so that the solver sees comparable magnitudes."""
    from scipy.optimize import lsq_linear

    sc = np.linalg.norm(A, axis=0)
    sc[sc == 0] = 1.0
    return lsq_linear(A / sc, b, bounds=(lo * sc, hi * sc), method="bvls").x / sc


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
                "poorly_determined": "poorly determined by the log, held near the starting file's value by its "
                                     "tolerance" + (f" (+- {se:.3g})" if se else ""),
                "at_bound": "NOT determined: the fit left it at its bound",
                "kept": "NOT identified: the starting rig file's value"}[st]
        notes[f"joints[{int(i) - 1}].{table}.{key}"] = text
    valves = report.get("valves") or {}
    for i, st in enumerate(valves.get("status") or ()):
        se = valves["standard_error"][i]
        notes[f"joints[{i}].valve.rated_flow"] = {
            "determined": f"x {valves['ratio'][i]:.4f} of the starting file's, determined by the log's commands "
                          "and pressures" + (f" (+- {se:.2g})" if se else ""),
            "poorly_determined": f"x {valves['ratio'][i]:.4f} of the starting file's, poorly determined by the log"
                                 + (f" (+- {se:.2g})" if se else ""),
            "implausible": "NOT identified: the fit lay outside 0.5..2 x this value; the starting file's",
            "misfit": "NOT identified: the valve law did not explain the log's flows; the starting file's",
            "not_excited": "NOT identified: the valve barely opened in the log; the starting file's",
            "kept": "the starting file's (it states its valves exact)"}[st]
    ov = valves.get("overlap")
    if ov and ov["status"] in ("determined", "poorly_determined"):
        was = "none stated" if ov["nominal"] is None else f"{ov['nominal']:g} V"
        se = f" (+- {ov['standard_error']:.2g} V)" if ov["standard_error"] else ""
        poor = "; poorly determined" if ov["status"] != "determined" else ""
        notes["hydraulics.valve_deadband"] = f"the spools' overlap from the log's flows{se}; the starting file's: {was}{poor}"
    return notes
