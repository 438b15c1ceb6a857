"""Open-loop replay: Log -> the controller's step per sample -> Trace.

From the recorded states (t, q, pa, pb, ps, qref) recompute, sample by sample, what a
controller would have commanded (``ucmd1..4``, V) and what the payload estimator would have
estimated (``m_hat, m_lo, m_hi``, ``theta_<name>``, ``excitation``).  The controller is the
same object the simulator and live mode step (hydrolog.control.make_controller); DIARC's
estimate is its own PayloadEstimator (the indirect part), any other controller gets a
separate one fed the same samples.  Replaying a log that the simulator wrote with
``--controller diarc`` gives back the recorded ``u`` to rounding: the controller's state
depends only on logged quantities.

Figures: the tracking of the recorded motion (hydrolog.report.tracking, needs qref), the
commanded against the recorded valve voltage per joint (max and RMS of ucmd - u, where the
log has u), and the estimate (hydrolog.report.segments.estimate_summary).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np
import pandas as pd

from hydrolog.control.base import CONTROLLERS, Sample, make_controller
from hydrolog.errors import ControlError
from hydrolog.io.log import Log, joint_columns

#: channels each controller needs from a log (estimation needs pa, pb in any case for DIARC)
NEEDS = {"pid": ("q", "qref"), "diarc": ("q", "pa", "pb", "qref"), "diarc-noload": ("q", "pa", "pb", "qref")}


@dataclass(frozen=True)
class ReplayResult:
    """What a replay found.

    trace : Log, the input columns plus ucmd1..n (V) and the estimator's columns
    ucmd : ndarray, shape (N, n), V
    tracking : hydrolog.report.tracking.TrackingResult or None (no qref)
    stats : mapping: ``controller``, ``tracking`` (per joint and cartesian), ``command``
        (per joint ``max_diff_v``, ``rms_diff_v``, or None without u), ``estimate``
        (estimate_summary keys and ``events``) or None, ``samples_per_s``, ``log_s_per_s``
    """

    trace: Log
    ucmd: np.ndarray
    tracking: Any
    stats: Mapping[str, Any] = field(default_factory=dict)

    def to_frame(self) -> pd.DataFrame:
        """Per joint: tracking figures (deg) and commanded-vs-recorded voltage (V)."""
        n = self.ucmd.shape[1]
        d = {"joint": np.arange(1, n + 1)}
        if self.tracking is not None:
            tab = self.tracking.per_joint()
            for c in ("max_error_deg", "rmse_deg", "iae_deg_s"):
                d[c] = tab[c].to_numpy()
        cmd = self.stats.get("command")
        if cmd is not None:
            d["ucmd_max_diff_v"] = cmd["max_diff_v"]
            d["ucmd_rms_diff_v"] = cmd["rms_diff_v"]
        return pd.DataFrame(d)


def command_difference(ucmd, u):
    """max |ucmd - u| and RMS of ucmd - u per joint over samples where both are finite, V.

    ucmd, u : ndarray, shape (N, n), V
    """
    d = np.asarray(ucmd, float) - np.asarray(u, float)
    out_max, out_rms = [], []
    for i in range(d.shape[1]):
        di = d[np.isfinite(d[:, i]), i]
        out_max.append(float(np.max(np.abs(di))) if len(di) else float("nan"))
        out_rms.append(float(np.sqrt(np.mean(di**2))) if len(di) else float("nan"))
    return {"max_diff_v": out_max, "rms_diff_v": out_rms}


def _estimator_of(ctrl, rig, estimator_config):
    est = getattr(ctrl, "estimator", None)
    if est is not None and hasattr(est, "theta_hat"):
        return est, False  # DIARC's own: already updated by ctrl.step
    try:
        from hydrolog.estimation import PayloadEstimator
    except ImportError:  # pragma: no cover - the estimator package is part of hydrolog
        return None, False
    return PayloadEstimator(rig, estimator_config), True


def replay_log(log: Log, rig, controller: str = "diarc", controller_options=None,
               estimator_config=None) -> ReplayResult:
    """Replay ``log`` through ``controller`` (``pid``, ``diarc``, ``diarc-noload``).

    Parameters
    ----------
    log : hydrolog.io.Log with t, q1..4 and the channels the controller needs (see NEEDS)
    rig : hydrolog.rig.Rig the controller is built for
    controller_options : dict for the controller's factory
    estimator_config : hydrolog.estimation.EstimatorConfig for a separate estimator (non-DIARC)

    Raises
    ------
    ControlError : unknown controller.   LogReadError : a needed channel is missing (named).
    """
    if controller not in CONTROLLERS:
        raise ControlError(f"unknown controller '{controller}'; choose one of {', '.join(CONTROLLERS)}")
    n = log.n_joints or rig.n
    needs = NEEDS.get(controller, ("q", "pa", "pb", "qref"))
    log.require(["t"] + [c for p in needs for c in joint_columns(p, n)],
                what=f"replaying controller '{controller}'")
    ctrl = make_controller(controller, rig, **(controller_options or {}))
    ctrl.reset()
    est, separate = _estimator_of(ctrl, rig, estimator_config)
    if est is not None and separate and not log.has(*joint_columns("pa", n), *joint_columns("pb", n)):
        est = None  # no pressures: no estimate for a controller that does not need them
    if est is not None and separate:
        est.reset()

    fr = log.frame
    t = log.t
    N = len(t)
    q = log.block("q")
    qref = log.block("qref")
    nanblk = np.full((N, n), np.nan)
    pa = log.block("pa") if log.has(*joint_columns("pa", n)) else nanblk
    pb = log.block("pb") if log.has(*joint_columns("pb", n)) else nanblk
    ps = fr["ps"].to_numpy(float) if "ps" in fr.columns else None

    ucmd = np.empty((N, n))
    m_hat = np.full(N, np.nan)
    m_lo = np.full(N, np.nan)
    m_hi = np.full(N, np.nan)
    theta = np.full((N, len(rig.arm.param_names)), np.nan)
    excitation = np.full(N, np.nan)
    wall0 = time.perf_counter()
    for k in range(N):
        s = Sample(t=float(t[k]), q=q[k], pa=pa[k], pb=pb[k], qref=qref[k],
                   ps=None if ps is None else float(ps[k]))
        ucmd[k] = ctrl.step(s)
        if est is not None:
            if separate:
                est.update(s)
            m_hat[k] = est.m_hat
            m_lo[k], m_hi[k] = est.ci95
            theta[k] = est.theta_hat
            excitation[k] = getattr(est, "excitation", np.nan)
    if est is not None and N and hasattr(est, "finish"):
        est.finish()  # the estimator learns from a partly filled block at a log's end, as estimate_log does
        m_hat[-1] = est.m_hat
        m_lo[-1], m_hi[-1] = est.ci95
        theta[-1] = est.theta_hat
        excitation[-1] = getattr(est, "excitation", np.nan)
    wall = time.perf_counter() - wall0

    cols = {f"ucmd{i + 1}": ucmd[:, i] for i in range(n)}
    names = rig.arm.param_names
    events = list(getattr(est, "events", [])) if est is not None else []
    if est is not None:
        cols.update({"m_hat": m_hat, "m_lo": m_lo, "m_hi": m_hi})
        cols.update({f"theta_{nm}": theta[:, i] for i, nm in enumerate(names)})
        cols["excitation"] = excitation
    add = pd.DataFrame(cols)
    base = fr.drop(columns=[c for c in add.columns if c in fr.columns]).reset_index(drop=True)
    frame = pd.concat([base, add], axis=1)

    tracking = None
    if log.has(*joint_columns("qref", n)):
        from hydrolog.report.tracking import tracking_figures

        tracking = tracking_figures(t, q, qref, rig.arm.geom)
    command = None
    if log.has(*joint_columns("u", n)):
        command = command_difference(ucmd, log.block("u"))
    estimate = None
    if est is not None:
        from hydrolog.report.segments import estimate_summary

        m_true = fr["m_true"].to_numpy(float) if "m_true" in fr.columns else None
        estimate = estimate_summary(t, m_hat, m_lo, m_hi, m_true, events)
        estimate["events"] = events
        estimate["excitation"] = float(excitation[-1])
    stats = {
        "controller": controller,
        "samples": N,
        "tracking": None if tracking is None else {
            "per_joint": tracking.per_joint().to_dict(orient="list"), "cartesian": tracking.cartesian()},
        "command": command,
        "estimate": estimate,
        "samples_per_s": N / wall if wall > 0 else math.inf,
        "log_s_per_s": log.duration / wall if wall > 0 else math.inf,
    }
    extra = dict(log.meta.extra)
    extra.update({"kind": "trace", "events": events, "replay": {"controller": controller,
                                                              "command": command}})
    trace = Log(frame, log.meta).with_meta(extra=extra)
    return ReplayResult(trace=trace, ucmd=ucmd, tracking=tracking, stats=stats)
