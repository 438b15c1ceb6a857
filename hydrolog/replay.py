"""Open-loop replay: Log -> the controller's step per sample -> Trace.

From the recorded states (t, q, pa, pb, ps, qref) recompute, sample by sample, what a
controller would have commanded (``ucmd1..4``, V) and what the payload estimator would have
estimated (``m_hat, m_lo, m_hi``, ``theta_<name>``, ``excitation``).  The controller is the
same object the simulator and live mode step (hydrolog.control.make_controller); DIARC's
estimate is its own PayloadEstimator (the indirect part), any other controller gets a
separate one fed the same samples.  Replaying a log that the simulator wrote with
``--controller diarc`` gives back the recorded ``u`` to rounding: the controller's state
depends only on logged quantities.

Figures: the tracking of the recorded motion (hydrolog.metrics.tracking, needs qref), the
commanded against the recorded valve voltage per joint (max and RMS of ucmd - u, where the
log has u), and the estimate (hydrolog.metrics.segments.estimate_summary).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np
import pandas as pd

from hydrolog.control.base import CONTROLLERS, make_controller
from hydrolog.errors import ControlError
from hydrolog.estimation import PayloadEstimator
from hydrolog.io.log import Log, joint_columns
from hydrolog.metrics.segments import estimate_summary
from hydrolog.metrics.tracking import tracking_figures
from hydrolog.step import Estimator, Sample
from hydrolog.trace import ESTIMATE_BLOCKS, TraceRecorder, trace_log

#: channels each controller needs from a log (estimation needs pa, pb in any case for DIARC)
NEEDS = {"pid": ("q", "qref"), "diarc": ("q", "pa", "pb", "qref"), "diarc-noload": ("q", "pa", "pb", "qref")}


@dataclass(frozen=True)
class ReplayResult:
    """What a replay found.

    trace : Log, the input columns plus ucmd1..n (V) and the estimator's columns
    ucmd : ndarray, shape (N, n), V
    tracking : hydrolog.metrics.tracking.TrackingResult or None (no qref)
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


def _estimator_of(ctrl, rig, estimator_config) -> tuple[Estimator, bool]:
    """(estimator, separate): DIARC's own (already updated by ``ctrl.step``), else a new one."""
    est = getattr(ctrl, "estimator", None)
    if isinstance(est, Estimator):
        return est, False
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

    rec = TraceRecorder(("ucmd",) + (ESTIMATE_BLOCKS if est is not None else ()), n, rig.arm.param_names,
                        capacity=N)
    wall0 = time.perf_counter()
    for k in range(N):
        s = Sample(t=float(t[k]), q=q[k], pa=pa[k], pb=pb[k], qref=qref[k],
                   ps=None if ps is None else float(ps[k]))
        row = rec.row(k)
        rec.put(row, "ucmd", ctrl.step(s))
        if est is not None:
            if separate:
                est.update(s)
            rec.put_estimate(row, est)
    if est is not None and N:
        est.finish()  # the estimator learns from a partly filled block at a log's end, as estimate_log does
        rec.put_estimate(rec.row(N - 1), est)
    wall = time.perf_counter() - wall0
    ucmd = rec.block("ucmd")
    events = list(est.events) if est is not None else []

    tracking = None
    if log.has(*joint_columns("qref", n)):
        tracking = tracking_figures(t, q, qref, rig.arm.geom)
    command = None
    if log.has(*joint_columns("u", n)):
        command = command_difference(ucmd, log.block("u"))
    estimate = None
    if est is not None:
        m_true = fr["m_true"].to_numpy(float) if "m_true" in fr.columns else None
        estimate = estimate_summary(t, rec.block("m_hat"), rec.block("m_lo"), rec.block("m_hi"), m_true, events)
        estimate["events"] = events
        estimate["excitation"] = float(rec.block("excitation")[-1])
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
    trace = trace_log(log, rec.frame(), {"kind": "trace", "events": events,
                                         "replay": {"controller": controller, "command": command}})
    return ReplayResult(trace=trace, ucmd=ucmd, tracking=tracking, stats=stats)
