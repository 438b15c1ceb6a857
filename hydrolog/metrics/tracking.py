"""Tracking figures, defined once (docs/design.md "Figures, defined once").

Per joint: e = q - qref; max |e|, RMSE, IAE = integral of |e| dt (trapezoid), reported in
degrees.  Cartesian: the same on the load point's position p(q) - p(qref) (per world axis and
for the distance |p(q) - p(qref)|), reported in cm.  The handling study (paper Set 2) also
asks for the 95th percentile of |e|, the level the error stays under 95 % of the time.

Samples where q or qref is not finite (dropouts) are left out of every figure; IAE integrates
over the finite samples only (a gap adds nothing).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np
import pandas as pd

from hydrolog.model.kinematics import load_point

RAD2DEG = 180.0 / np.pi
M2CM = 100.0
AXES = ("x", "y", "z")


def error_figures(t, e):
    """max |e|, RMSE, IAE (trapezoid) and 95th percentile of |e| per column.

    Parameters
    ----------
    t : ndarray, shape (N,), s
    e : ndarray, shape (N, k), any unit (rows with a non-finite entry are dropped)

    Returns
    -------
    dict of ndarrays, shape (k,): ``max``, ``rmse``, ``iae`` (unit x s), ``p95``.
    """
    t = np.asarray(t, float)
    e = np.asarray(e, float)
    if e.ndim == 1:
        e = e[:, None]
    ok = np.isfinite(t) & np.all(np.isfinite(e), axis=1)
    t, a = t[ok], np.abs(e[ok])
    k = e.shape[1]
    if len(t) == 0:
        nan = np.full(k, np.nan)
        return {"max": nan, "rmse": nan, "iae": nan.copy(), "p95": nan.copy()}
    iae = np.trapezoid(a, t, axis=0) if len(t) > 1 else np.zeros(k)
    return {"max": a.max(0), "rmse": np.sqrt(np.mean(a**2, 0)), "iae": iae,
            "p95": np.percentile(a, 95, axis=0)}


@dataclass(frozen=True)
class TrackingResult:
    """Tracking of one run.

    t : ndarray, shape (N,), s
    e : ndarray, shape (N, 4), rad, joint errors q - qref
    e_cart : ndarray, shape (N, 3), m, load-point position error p(q) - p(qref), world axes
    stats : mapping of headline figures (deg, deg s, cm, cm s): ``max_error_deg_j<i>``,
        ``rmse_deg_j<i>``, ``iae_deg_s_j<i>``, ``p95_deg_j<i>``, the worst joint's
        ``max_error_deg`` ..., and ``cart_max_error_cm``, ``cart_rmse_cm``, ``cart_iae_cm_s``,
        ``cart_p95_cm`` (on the distance |p(q) - p(qref)|), plus per axis ``cart_max_error_cm_x``...
    """

    t: np.ndarray
    e: np.ndarray
    e_cart: np.ndarray
    stats: Mapping[str, float] = field(default_factory=dict)

    def per_joint(self) -> pd.DataFrame:
        """Table 2's form: one row per joint (joint 1-based, max_error_deg, rmse_deg, iae_deg_s, p95_deg)."""
        n = self.e.shape[1]
        return pd.DataFrame({
            "joint": np.arange(1, n + 1),
            "max_error_deg": [self.stats[f"max_error_deg_j{i}"] for i in range(1, n + 1)],
            "rmse_deg": [self.stats[f"rmse_deg_j{i}"] for i in range(1, n + 1)],
            "iae_deg_s": [self.stats[f"iae_deg_s_j{i}"] for i in range(1, n + 1)],
            "p95_deg": [self.stats[f"p95_deg_j{i}"] for i in range(1, n + 1)],
        })

    def cartesian(self) -> dict[str, float]:
        """Load-point figures: max_error_cm, rmse_cm, iae_cm_s, p95_cm (on the distance)."""
        s = self.stats
        return {"max_error_cm": s["cart_max_error_cm"], "rmse_cm": s["cart_rmse_cm"],
                "iae_cm_s": s["cart_iae_cm_s"], "p95_cm": s["cart_p95_cm"]}

    def to_frame(self) -> pd.DataFrame:
        """One row per signal (j1..j4 in deg, load point x, y, z and |e| in cm) with max, rmse, iae, p95."""
        rows = []
        for _, r in self.per_joint().iterrows():
            rows.append({"signal": f"j{int(r.joint)}", "unit": "deg", "max": r.max_error_deg,
                         "rmse": r.rmse_deg, "iae": r.iae_deg_s, "p95": r.p95_deg})
        s = self.stats
        for ax in AXES + ("norm",):
            rows.append({"signal": f"load_{ax}", "unit": "cm", "max": s[f"cart_max_error_cm_{ax}"],
                         "rmse": s[f"cart_rmse_cm_{ax}"], "iae": s[f"cart_iae_cm_s_{ax}"],
                         "p95": s[f"cart_p95_cm_{ax}"]})
        return pd.DataFrame(rows)

    def series(self) -> pd.DataFrame:
        """The error time series: t, e1..e4 (deg), ex, ey, ez, e_norm (cm)."""
        d = {"t": self.t}
        for i in range(self.e.shape[1]):
            d[f"e{i + 1}_deg"] = self.e[:, i] * RAD2DEG
        for k, ax in enumerate(AXES):
            d[f"e{ax}_cm"] = self.e_cart[:, k] * M2CM
        d["e_norm_cm"] = np.linalg.norm(self.e_cart, axis=1) * M2CM
        return pd.DataFrame(d)


def tracking_figures(t, q, qref, geom) -> TrackingResult:
    """The docs/design.md tracking figures of one run.

    Parameters
    ----------
    t : ndarray, shape (N,), s
    q, qref : ndarray, shape (N, 4), rad, measured and desired joint angles
    geom : hydrolog.model.kinematics.Geometry (``rig.arm.geom``) for the load point

    Returns
    -------
    TrackingResult
    """
    t = np.asarray(t, float)
    q = np.asarray(q, float)
    qref = np.asarray(qref, float)
    e = q - qref
    ok = np.all(np.isfinite(q), 1) & np.all(np.isfinite(qref), 1)
    e_cart = np.full((len(t), 3), np.nan)
    if ok.any():
        e_cart[ok] = load_point(geom, q[ok]) - load_point(geom, qref[ok])
    fj = error_figures(t, e)
    stats: dict[str, float] = {}
    for key, src, scale in (("max_error_deg", "max", RAD2DEG), ("rmse_deg", "rmse", RAD2DEG),
                            ("iae_deg_s", "iae", RAD2DEG), ("p95_deg", "p95", RAD2DEG)):
        vals = fj[src] * scale
        for i, v in enumerate(vals, 1):
            stats[f"{key}_j{i}"] = float(v)
        stats[key] = float(np.nanmax(vals)) if np.isfinite(vals).any() else float("nan")
    norm = np.linalg.norm(e_cart, axis=1)[:, None]
    fc = error_figures(t, np.hstack([e_cart, norm]))
    for key, src in (("cart_max_error_cm", "max"), ("cart_rmse_cm", "rmse"),
                     ("cart_iae_cm_s", "iae"), ("cart_p95_cm", "p95")):
        vals = fc[src] * M2CM
        for k, ax in enumerate(AXES + ("norm",)):
            stats[f"{key}_{ax}"] = float(vals[k])
        stats[key] = float(vals[3])
    return TrackingResult(t=t, e=e, e_cart=e_cart, stats=stats)


def log_tracking(log, rig) -> TrackingResult:
    """:func:`tracking_figures` of a :class:`hydrolog.io.Log` (needs q and qref channels)."""
    n = log.n_joints
    log.require(["t"] + [f"q{i}" for i in range(1, n + 1)] + [f"qref{i}" for i in range(1, n + 1)],
                what="tracking figures")
    return tracking_figures(log.t, log.block("q"), log.block("qref"), rig.arm.geom)
