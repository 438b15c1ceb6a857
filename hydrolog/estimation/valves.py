"""The valves' flow gains from a log's commands, angles and pressures (part of ``hydrolog calibrate``).

Each chamber's continuity (eq. 4, per chamber: :func:`hydrolog.model.hydraulics.pressure_rates`)
integrated over a window of the log, with eq. 5's orifice flow (``Q = kq u_s sqrt(dP)``,
:func:`hydrolog.model.hydraulics.orifice_flow`) on the valve's spool position ``u_s``:

    kq sum u_s sqrt(dP_1) dt = A_a dx + C_l sum (pa - pb) dt + sum (V_a / beta) dpa      chamber a
    kq sum u_s sqrt(dP_2) dt = A_b dx + C_l sum (pa - pb) dt - sum (V_b / beta) dpb      chamber b

is one row ``a kq = y`` per chamber and window: linear in the valve's flow gain kq, with no
derivative of a measured signal (the piston's travel dx and the pressure steps sum over the
window).  The spool follows the logged command through the file's first-order lag (``valve.
time_constant``) held over each sample, less the spools' overlap, clipped at ``u_max``, as the
controller's inverse of eq. 5 assumes.  The overlap (one for all valves, as ``hydraulics.
valve_deadband``) comes first, from a scan of the valves' summed residual (:func:`fit_overlap`);
then each gain by least squares with the rig file's ``tolerances.valve_flow`` as its prior, as
the link masses' (:mod:`hydrolog.estimation.calibrate`).

Why: the valves' flow gains lie within +-10 % of their datasheet (``tolerances.valve_flow``), and
the flow a valve gives short of what the controller's inverse expects is a velocity error of
that share of the joint's speed, which no term of the law removes during a fast move
(docs/drawn-rigs.md, "The valves' flow-gain spread and k1" and "The valves calibrated").

Pure numerics: arrays and a rig in, numbers out.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hydrolog.estimation.batch import residual_scale  # the masses' row variance, batch means
from hydrolog.model.actuators import ActuatorSet
from hydrolog.model.hydraulics import land_drops, orifice_flow, spool_opening

#: s: the window each row integrates over (long against the spool lag and the sampling, so that the
#: lag's and the pressure noise's share of a row is small; short against a move)
WINDOW = 0.5
#: a valve whose fitted gain lies outside this range x the file's is not the valve the model
#: describes (a command logged in other units, a reversed sign): its gain is kept
PLAUSIBLE = (0.5, 2.0)
#: a window whose piston comes within this share of the stroke of an end stop is left out
STOP_MARGIN = 0.01
#: the spools' overlap is scanned over [0, OVERLAP_MAX u_max] where the file states none (a 10 %
#: overlapped spool is already a poor proportional valve), else over [0, max(2 stated, ... / 4)]
OVERLAP_MAX = 0.1
#: points of that scan (its minimum refined by a parabola)
OVERLAP_GRID = 41
#: a valve whose rows the fitted law leaves more than this share unexplained (residual RMS over the
#: rows' RMS; 0.3-0.9 % on the simulated rigs) is not the valve the model describes (chambers swapped
#: in the channel map, a pressure sensor on the wrong port, a valve of another kind): its gain is kept
MISFIT_SHARE = 0.10
#: samples: a run of at most this many dropped samples (an angle or a pressure) is bridged by a
#: straight line; a longer one leaves its window out
MAX_GAP = 3


def held_intervals(t):
    """How long each logged command was held, shape (N - 1,), s.  A controller holds its command for
    its period; a log's stamps jitter about that (a receive time, a busy logger), and a flow summed
    over the stamps' own intervals carried the jitter in as a bias (0.4 % low at 4 ms of jitter on
    25 ms).  Where every stamp lies within 0.45 of a period of a uniform grid from the first stamp
    to the last (no row missing), each interval is that grid's period; else (rows missing, a clock
    that drifts, irregular logging) the stamps' own intervals."""
    t = np.asarray(t, float)
    d = np.diff(t)
    if len(t) < 3 or not np.isfinite(t).all() or not t[-1] > t[0]:
        return d
    T = (t[-1] - t[0]) / (len(t) - 1)
    if np.max(np.abs(t - t[0] - np.arange(len(t)) * T)) < 0.45 * T:
        return np.full(len(d), T)
    return d


def bridge_gaps(z, longest: int = MAX_GAP):
    """``z`` (N, n) with each run of at most ``longest`` non-finite samples filled by a straight
    line between its neighbours (a dropped sample of an angle or a pressure); longer runs stay
    NaN, and the windows that hold them are left out."""
    z = np.array(z, float)
    for j in range(z.shape[1]):
        bad = ~np.isfinite(z[:, j])
        if not bad.any() or bad.all():
            continue
        idx = np.arange(len(z))
        filled = np.interp(idx, idx[~bad], z[~bad, j])
        # the length of the run each bad sample belongs to
        edges = np.diff(np.concatenate([[0], bad.astype(int), [0]]))
        starts, ends = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]
        for a, b in zip(starts, ends):
            if b - a <= longest and a > 0 and b < len(z):
                z[a:b, j] = filled[a:b]
    return z


def spool_mean(u, dt, tau):
    """The spool's mean position over each sample interval, shape (N - 1, n), V.

    u : (N, n) V, the command held over each interval (zero-order hold, already clipped);
    dt : (N - 1,) s; tau : (n,) s, the spool's first-order lag.  The spool starts at u[0].
    Over an interval of length dt from s_k under command u_k (exact for a first-order lag):
    s_{k+1} = s_k + a (u_k - s_k), a = 1 - exp(-dt / tau), and its mean is
    u_k + (s_k - u_k) a tau / dt.
    """
    u = np.asarray(u, float)
    a = 1.0 - np.exp(-np.asarray(dt, float)[:, None] / np.asarray(tau, float))
    s = np.empty_like(u)
    s[0] = u[0]
    for k in range(len(u) - 1):
        s[k + 1] = s[k] + a[k] * (u[k] - s[k])
    return u[:-1] + (s[:-1] - u[:-1]) * a * np.asarray(tau, float) / np.asarray(dt, float)[:, None]


class _Rows:
    """The windowed rows ``a kq = y`` of every chamber (module docstring) for one log, at any overlap.

    t : (N,) s; q : (N, n) rad; pa, pb : (N, n) Pa; ps : (N,) Pa (NaN: the file's supply);
    u : (N, n) V, the logged valve commands; window : s.  What does not depend on the overlap (the
    spool's mean over each interval, the land drops' pressures, the right-hand sides ``Y`` summed
    per window, the intervals left out) is computed once here; :meth:`rows` gives the flows at an
    overlap.  A window with a non-finite sample, or whose piston comes within STOP_MARGIN of an end
    stop, is NaN.
    """

    def __init__(self, t, q, pa, pb, ps, u, rig, window: float = WINDOW):
        t = np.asarray(t, float)
        h = rig.hydraulics
        acts = ActuatorSet.from_rig(rig)
        tau = np.array([j.valve.time_constant for j in rig.joints])
        u_max = np.array([j.valve.u_max for j in rig.joints])
        self.dt = dt = held_intervals(t)
        q, pa, pb = (bridge_gaps(z) for z in (q, pa, pb))
        ps = np.where(np.isfinite(ps), ps, h.supply_pressure)
        uc = np.clip(np.nan_to_num(np.asarray(u, float)), -u_max, u_max)
        self.sm = spool_mean(uc, np.where(dt > 0, dt, np.inf), tau)  # NaN dt: that interval's window is out
        x = acts.piston_position(q)
        Va, Vb = acts.chamber_volumes(x)
        mid = lambda z: (z[:-1] + z[1:]) / 2  # noqa: E731  (the interval's mean, trapezoid)
        self.pam, self.pbm, self.psm, self.pt = mid(pa), mid(pb), mid(ps)[:, None], h.tank_pressure
        dx = np.diff(x, axis=0)
        leak = acts.leakage * (self.pam - self.pbm) * dt[:, None]
        beta = h.bulk_modulus
        ya = acts.area_a * dx + leak + mid(Va) * np.diff(pa, axis=0) / beta  # eq. 4, chamber a
        yb = acts.area_b * dx + leak - mid(Vb) * np.diff(pb, axis=0) / beta  # eq. 4, chamber b
        bad = ~(np.isfinite(ya) & np.isfinite(yb) & np.isfinite(self.pam) & np.isfinite(self.pbm))
        bad |= ~np.isfinite(np.asarray(u, float)[:-1])
        margin = STOP_MARGIN * acts.stroke
        bad |= ~((x[:-1] >= margin) & (x[:-1] <= acts.stroke - margin))
        self.bad = bad
        self.n_win = max(1, int(round(window / np.nanmedian(dt))))
        self.Y = np.stack([self._sums(ya), self._sums(yb)], 1)  # (K, 2, n), m^3

    def _sums(self, z):
        K = len(self.dt) // self.n_win
        z = np.where(self.bad, np.nan, z)[: K * self.n_win]
        return z.reshape(K, self.n_win, -1).sum(1)

    def rows(self, db):
        """(A, Y), each shape (K, 2, n), with the spools' overlap ``db`` V: A in m^3 / kq, Y in m^3."""
        se = spool_opening(self.sm, db)  # the overlap: no flow inside it
        dp1, dp2 = land_drops(se, self.pam, self.pbm, self.psm, self.pt)  # eq. 5's two lands
        ga = orifice_flow(se, dp1)[0] * self.dt[:, None]  # the flow into chamber a over the interval, per kq
        gb = orifice_flow(se, dp2)[0] * self.dt[:, None]  # and out of chamber b
        return np.stack([self._sums(ga), self._sums(gb)], 1), self.Y


def _ratios(A, Y, kq0):
    """Per valve, the log-alone least-squares ratio kq / kq0 and its rows (a, y, residual), from rows
    in kq; None where the valve barely opened."""
    out = []
    for j in range(A.shape[2]):
        a, y = A[:, :, j] * kq0[j], Y[:, :, j]  # rows in the ratio r = kq / kq0
        ok = np.isfinite(a).all(1) & np.isfinite(y).all(1)
        a, y = a[ok], y[ok]
        aa = float(np.sum(a * a))
        if len(a) < 4 or aa <= 0 or np.sqrt(aa) < 1e-3 * np.sqrt(np.sum(y * y)) or not np.any(y):
            out.append(None)
            continue
        r = float(np.sum(a * y) / aa)
        out.append((r, a, y, y - r * a))
    return out


def fit_overlap(rows: _Rows, rig, kq0):
    """The spools' overlap (one for every valve, as ``hydraulics.valve_deadband``) that explains the
    log's flows best: a scan of the valves' summed residual, each valve's gain fitted at each
    overlap, with the file's stated overlap and ``tolerances.valve_deadband`` as the prior (none
    where the file states no overlap).  Returns (db V, its standard error V or None, status)."""
    u_max = min(j.valve.u_max for j in rig.joints)
    stated = rig.hydraulics.valve_deadband
    tol = float(rig.tolerances.valve_deadband)
    hi = OVERLAP_MAX * u_max if stated is None else max(2.0 * stated, OVERLAP_MAX * u_max / 4)
    grid = np.linspace(0.0, hi, OVERLAP_GRID)
    base = _ratios(*rows.rows(float(stated or 0.0)), kq0)
    if all(b is None for b in base):
        return float(stated or 0.0), None, "not_excited"
    # each valve's residual counted at its variance under the stated overlap
    s2 = [None if b is None else max(float(np.mean(b[3] ** 2)), 1e-300) for b in base]
    cost = np.zeros(len(grid))
    for g, db in enumerate(grid):
        for b, v in zip(_ratios(*rows.rows(float(db)), kq0), s2):
            if v is not None:
                cost[g] += np.inf if b is None else float(np.sum(b[3] ** 2)) / v
    sd = tol * stated if stated else None
    if sd:
        cost = cost + ((grid - stated) / sd) ** 2
    k = int(np.argmin(cost))
    if k == 0 and np.isfinite(cost[:2]).all():
        return 0.0, None, "determined"  # no overlap: a spool that opens at once (0 V is a bound of physics)
    if k == len(grid) - 1 or not np.isfinite(cost[k - 1:k + 2]).all():
        return float(grid[k]), None, "at_bound"
    c0, c1, c2 = cost[k - 1:k + 2]
    step = grid[1] - grid[0]
    curv = (c0 - 2 * c1 + c2) / step**2
    if curv <= 0:
        return float(grid[k]), None, "at_bound"
    db = float(grid[k] + step * (c0 - c2) / (2 * (c0 - 2 * c1 + c2)))  # the parabola's vertex
    se = float(np.sqrt(2.0 / curv))  # cost = chi^2: its curvature 2 / se^2
    status = "poorly_determined" if sd and se > 0.5 * sd else "determined"
    return db, se, status


def fit_valve_gains(t, q, pa, pb, ps, u, rig, window: float = WINDOW, overlap: bool = True) -> dict:
    """Each valve's flow gain kq from the log (module docstring), with the rig file's
    ``tolerances.valve_flow`` as the prior; with ``overlap``, the spools' overlap first
    (:func:`fit_overlap`), and the gains at it.

    Returns a dict: ``kq`` (n,) the file's or identified gains, m^3/(s V sqrt(Pa));
    ``nominal`` (n,) the file's; ``ratio`` (n,) identified / file; ``standard_error`` (n,) the
    ratio's (posterior, the rows counted at their residual variance; None where not
    identified); ``log_alone`` (n,) the ratio from the log alone; ``status`` per joint:
    "determined", "poorly_determined" (the log did not halve the file's spread), "implausible"
    (outside PLAUSIBLE x the file's: kept), "misfit" (the law leaves more than MISFIT_SHARE of
    the rows unexplained: kept), "not_excited" (the valve barely opened: kept) or "kept" (the
    file states its valves exact: tolerances.valve_flow = 0); ``residual_share`` (n,)
    the rows' residual RMS over their RMS; ``windows`` (n,) rows used; ``overlap`` the spools'
    overlap (V, nominal, standard error, status) the gains were fitted at.
    """
    rows = _Rows(t, q, pa, pb, ps, u, rig, window)
    kq0 = np.array([j.valve.kq for j in rig.joints])
    stated = rig.hydraulics.valve_deadband
    if overlap:
        db, db_se, db_status = fit_overlap(rows, rig, kq0)
    else:
        db, db_se, db_status = float(stated or 0.0), None, "kept"
    A, Y = rows.rows(db)
    tol = float(rig.tolerances.valve_flow)
    n = rig.n
    ratio = np.ones(n)
    alone = np.full(n, np.nan)
    se = np.full(n, np.nan)
    share = np.full(n, np.nan)
    used = np.zeros(n, int)
    status = []
    for j, fit in enumerate(_ratios(A, Y, kq0)):
        if fit is None:
            status.append("not_excited")
            continue
        r_log, a, y, res = fit
        used[j] = a.size
        alone[j] = r_log
        share[j] = float(np.sqrt(np.mean(res**2) / max(np.mean(y**2), 1e-300)))
        if tol <= 0:
            status.append("kept")
            continue
        if not PLAUSIBLE[0] <= r_log <= PLAUSIBLE[1]:
            status.append("implausible")  # what the log alone says: a command in other units or sign
            continue
        if share[j] > MISFIT_SHARE:
            status.append("misfit")  # the valve law does not explain this chamber's flows: no gain from it
            continue
        s2 = residual_scale(res, 4)  # a row's variance, its neighbours' correlation counted
        aa = float(np.sum(a * a))
        prec = aa / s2 + 1.0 / tol**2 if s2 > 0 else np.inf
        r = (float(np.sum(a * y)) / s2 + 1.0 / tol**2) / prec if s2 > 0 else r_log
        ratio[j] = r
        se[j] = float(np.sqrt(1.0 / prec)) if np.isfinite(prec) else 0.0
        status.append("poorly_determined" if se[j] > 0.5 * tol else "determined")
    opt = lambda v: [float(x) if np.isfinite(x) else None for x in v]  # noqa: E731
    return {"kq": (kq0 * ratio).tolist(), "nominal": kq0.tolist(), "ratio": ratio.tolist(),
            "standard_error": opt(np.where([s in ("determined", "poorly_determined") for s in status], se, np.nan)),
            "log_alone": opt(alone), "status": status, "residual_share": opt(share), "windows": used.tolist(),
            "prior_sd": tol, "window_s": float(window),
            "overlap": {"value": db, "nominal": stated, "standard_error": db_se, "status": db_status}}


def with_valve_gains(rig, kq):
    """``rig`` with each valve's flow gain set to ``kq`` (n,), m^3/(s V sqrt(Pa)), through its rated
    flow (Valve.kq = rated_flow / (u_max sqrt(rated_dp / 2)))."""
    joints = tuple(dataclasses.replace(j, valve=dataclasses.replace(
        j.valve, rated_flow=float(k) * j.valve.u_max * (j.valve.rated_dp / 2.0) ** 0.5))
        for j, k in zip(rig.joints, kq))
    return dataclasses.replace(rig, joints=joints)
