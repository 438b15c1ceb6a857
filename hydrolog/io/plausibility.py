"""Is this log what its rig file describes?  Checks made before estimating (docs/verdicts.md).

One function, :func:`check_log`, serves ``hydrolog estimate`` (through
:func:`hydrolog.estimation.estimate_log`) and ``hydrolog inspect``, so both report the same
findings.  It depends only on the rig, the Log and the errors, so io and estimation can both
import it.  Every bound is derived from the rig file:

- time: the log's median sample step against the rig's ``sample_time`` (a step 1000 times
  the rig's is a clock in milliseconds, and so on for the time units of the channel maps);
  time that went back (reported by the reader, which drops the stretch that repeats times
  already seen and marks the break, :mod:`hydrolog.io.align`) and time that does not
  increase in a Log built in memory;
- angles: each joint's reach, the angles at which its actuator is inside its stroke with a
  positive moment arm (which contains ``[q_min, q_max]``), widened by five sigma of the angle
  sensor's noise and one resolution step; a channel that fits the reach only read as
  degrees (or mrad) is recognised as such;
- angle rate: the fastest the joint can move, ``Q_max / (min(A_a, A_b) mu_min)`` with
  ``Q_max`` the smaller of the pump's flow and the valve's flow at full opening under the
  whole supply-to-tank drop; twice that (plus the sensor noise's apparent rate) is allowed;
- pressures: between ``-(1 bar + 5 sigma)`` (a gauge sensor at vacuum) and the sensors' full
  scale ``pressure_max`` (+2 % + 5 sigma); and a moving arm's chamber pressures must reach
  2 % of the supply pressure: when their 99th percentile does not but it would in bar (kPa,
  MPa, psi, mbar) the unit is named; the supply channel's median between half the relief
  setting and the relief's full-flow pressure (+10 %) (a doubt about the rig file, not the log);
- a stuck pressure sensor: a chamber channel that repeats one reading, bit for bit, for longer
  than its noise allows (the rig file's ``pressure_noise`` against its resolution: two noisy
  readings agree with probability ``p``, a run of ``k`` with ``p^(k-1)``, so ``k`` is the run
  that one log in a thousand of this length would show by chance) while its joint sweeps a
  twentieth of its range, away from the sensor's rails (where clipping makes repeats natural).

A channel whose finite samples lie more than half outside its bounds (or whose steps exceed
the rate more than a fifth of the time) is implausible throughout; fewer bad samples are
left out one by one.  Every sample of an implausible channel the estimator needs is bad, so
such a log has no usable sample.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from hydrolog.io.log import TIME_WENT_BACK, Log

#: a channel with more than this share of its samples outside its bounds is implausible
IMPLAUSIBLE_SHARE = 0.5
#: a joint whose angle steps exceed its rate bound more often than this is implausible
RATE_SHARE = 0.2
#: chamber pressures whose 99th percentile stays below this share of the supply are off scale
WORKING_SHARE = 0.02
#: the reader's gap definition (hydrolog.io.align): a step above 1.5 sample periods
PERIOD_FACTOR = 1.5
#: a stuck reading: the chance that a log of this length shows one such run from noise alone
STUCK_FALSE_ALARM = 1e-3
#: and the joint it belongs to sweeps at least this share of its range while it holds
STUCK_MOTION_SHARE = 0.05
#: repeats of a reading are natural (the noise is below the resolution) above this probability:
#: the check cannot tell a still channel from a stuck one and is not made
STUCK_MAX_REPEAT = 0.5

_TIME_UNITS = {"ms": 1e-3, "us": 1e-6, "ns": 1e-9}
_PRESSURE_UNITS = {"kPa": 1e3, "bar": 1e5, "MPa": 1e6, "psi": 6894.757293168361, "mbar": 1e2}
_ANGLE_UNITS = {"deg": math.pi / 180.0, "mrad": 1e-3}
_LEVELS = ("ok", "doubtful", "unusable")


@dataclass(frozen=True)
class Finding:
    """One thing seen.  check : which check; level : "doubtful" or "unusable"; message : one
    sentence, what was seen and what to do; channels : the channels it concerns."""

    check: str
    level: str
    message: str
    channels: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        return {"check": self.check, "level": self.level, "message": self.message,
                "channels": list(self.channels)}


@dataclass(frozen=True)
class Plausibility:
    """What :func:`check_log` found.

    findings : tuple of Finding; bad : (N,) bool, samples the estimator must not use;
    implausible : channels implausible throughout; bounds : per check, the figures used
    """

    findings: tuple[Finding, ...]
    bad: np.ndarray
    implausible: tuple[str, ...] = ()
    bounds: dict = field(default_factory=dict)

    @property
    def verdict(self) -> str:
        return worst_level(f.level for f in self.findings)

    def to_dict(self) -> dict:
        return {"verdict": self.verdict, "findings": [f.to_dict() for f in self.findings],
                "implausible_channels": list(self.implausible), "bad_samples": int(self.bad.sum()),
                "bounds": self.bounds}


def worst_level(levels) -> str:
    """The worst of "ok", "doubtful", "unusable" (``ok`` for none)."""
    return _LEVELS[max((_LEVELS.index(x) for x in levels), default=0)]


# ---------------------------------------------------------------- bounds from the rig file


def joint_reach(rig) -> np.ndarray:
    """Each joint's reach, rad, shape (n, 2): the angles around ``[q_min, q_max]`` at which its
    actuator's piston is inside the stroke and the moment arm is positive."""
    acts = rig.actuators
    out = np.empty((rig.n, 2))
    for i, j in enumerate(rig.joints):
        grid = np.linspace(j.q_min - math.pi, j.q_max + math.pi, 4001)
        Q = np.tile([[jj.q_min for jj in rig.joints]], (len(grid), 1))
        Q[:, i] = grid
        x = acts.piston_position(Q)[:, i]  # elementwise over a leading axis of states
        mu = acts.mu(Q)[:, i]
        inside = (x >= 0) & (x <= j.actuator.stroke) & (mu > 0)
        inside |= (grid >= j.q_min) & (grid <= j.q_max)
        k_lo = k_hi = int(np.searchsorted(grid, 0.5 * (j.q_min + j.q_max)))
        while k_lo > 0 and inside[k_lo - 1]:
            k_lo -= 1
        while k_hi < len(grid) - 1 and inside[k_hi + 1]:
            k_hi += 1
        out[i] = (min(grid[k_lo], j.q_min), max(grid[k_hi], j.q_max))
    s = rig.sensors
    margin = 5.0 * s.angle_noise + s.angle_step
    return out + np.array([-margin, margin])


def max_joint_rate(rig) -> np.ndarray:
    """The fastest each joint can move, rad/s, shape (n,) (module notes)."""
    acts = rig.actuators
    h = rig.hydraulics
    dp = max(h.supply_pressure + h.pump_flow / h.relief_gain - h.tank_pressure, 0.0)
    reach = np.array([[j.q_min, j.q_max] for j in rig.joints])
    grid = np.linspace(reach[:, 0], reach[:, 1], 201)
    mu_min = np.min(np.abs(acts.mu(grid)), axis=0)
    out = np.empty(rig.n)
    for i, j in enumerate(rig.joints):
        q_valve = j.valve.rated_flow * math.sqrt(dp / j.valve.rated_dp)
        q_max = min(h.pump_flow, q_valve)
        area = min(acts.area_a[i], acts.area_b[i]) if acts.area_b[i] > 0 else acts.area_a[i]
        out[i] = q_max / (area * max(mu_min[i], 1e-6))
    return out


def pressure_bounds(rig) -> tuple[float, float]:
    """(low, high) Pa a pressure reading can take on this rig's sensors."""
    s = rig.sensors
    return -(1e5 + 5.0 * s.pressure_noise), 1.02 * s.pressure_max + 5.0 * s.pressure_noise


# ---------------------------------------------------------------- the checks


def check_log(log: Log, rig) -> Plausibility:
    """Check a log against its rig file (module notes); never raises on odd data."""
    N = len(log)
    bad = np.zeros(N, bool)
    findings: list[Finding] = []
    implausible: list[str] = []
    bounds: dict = {}
    cols = set(log.frame.columns)
    if N == 0:
        return Plausibility((Finding("samples", "unusable", "the log holds no samples: nothing to estimate from"),),
                            bad, (), bounds)
    t = log.t
    for w in log.meta.warnings:     # what the reader could not read (docs/reading.md): doubtful
        findings.append(Finding("read", "doubtful", w))
    _check_time(log, t, rig, findings, bad, bounds)
    n = rig.n
    q_cols = [f"q{i}" for i in range(1, n + 1) if f"q{i}" in cols]
    reach = joint_reach(rig)
    bounds["angle_reach_rad"] = reach.tolist()
    for c in q_cols:
        i = int(c[1:]) - 1
        v = log.frame[c].to_numpy(float)
        out = _outside(v, *reach[i])
        _judge(c, v, out, reach[i], "angle", rig, findings, bad, implausible,
               units=_ANGLE_UNITS, what=f"joint {rig.joints[i].name}'s reach "
                                        f"[{reach[i, 0]:.3f}, {reach[i, 1]:.3f}] rad")
    _check_rates(log, t, q_cols, rig, findings, bad, implausible, bounds)
    _check_pressures(log, rig, findings, bad, implausible, bounds)
    _check_stuck(log, rig, findings, bad, implausible, bounds)
    if bad.all() and not any(f.level == "unusable" for f in findings):
        findings.append(Finding("samples", "unusable",
                                "no sample is usable: every one has an implausible channel (above); "
                                "fix the log's units or channels, or use the rig file of the machine it comes from"))
    return Plausibility(tuple(findings), bad, tuple(implausible), bounds)


def _outside(v, lo, hi):
    with np.errstate(invalid="ignore"):
        return np.isfinite(v) & ((v < lo) | (v > hi))


def _judge(c, v, out, rng, check, rig, findings, bad, implausible, units, what):
    """Findings for one channel whose out-of-bounds samples are ``out``."""
    fin = np.isfinite(v)
    n_fin = int(fin.sum())
    n_out = int(out.sum())
    if n_fin == 0 or n_out == 0:
        return
    share = n_out / n_fin
    if share > IMPLAUSIBLE_SHARE:
        implausible.append(c)
        bad[:] = True
        unit = _recognise(v[fin], rng, units)
        if unit:
            msg = (f"{c}: {share:.0%} of its values lie outside {what}, but read as {unit} they fit it: "
                   f"the log holds {unit}; set unit = \"{unit}\" on the {check} channels of the channel map (--map)")
        else:
            msg = (f"{c}: {share:.0%} of its values lie outside {what} (from {np.min(v[fin]):.4g} to "
                   f"{np.max(v[fin]):.4g}): a wrong channel, unit or rig file; check the channel map and the rig file")
        findings.append(Finding(check, "unusable", msg, (c,)))
        return
    bad |= out
    findings.append(Finding(check, "doubtful", f"{c}: {n_out} of {n_fin} values ({share:.1%}) lie outside {what} "
                                               f"and were left out; check the sensor and its wiring", (c,)))


def _recognise(v, rng, units):
    """The unit in which values ``v`` (read as SI) fit ``rng`` (lo, hi) and still span 5 % of
    it (values that only shrink to near zero are not recognised), or None."""
    lo, hi = rng
    for name, f in units.items():
        x = v * f
        spread = np.percentile(x, 99) - np.percentile(x, 1)
        if np.mean((x >= lo) & (x <= hi)) >= 0.99 and spread >= 0.05 * (hi - lo):
            return name
    return None


def _check_time(log, t, rig, findings, bad, bounds):
    ts = float(rig.sample_time)
    d = np.diff(t)
    back: dict[str, list[str]] = {}  # the reader's finding, per channel: one finding per jump
    for issue in log.meta.issues:
        ch, sep, rest = issue.partition(": ")
        if sep and rest.startswith(TIME_WENT_BACK):
            back.setdefault(rest, []).append(ch)
    for rest, chans in back.items():
        where = "every channel" if len(chans) >= len(log.frame.columns) - 1 else ", ".join(chans)
        findings.append(Finding("time", "doubtful", f"{rest} ({where}); the estimate restarted at the break and "
                                                    f"infers no load change from it; check the recorder's clock",
                                tuple(chans)))
    if len(d) == 0:
        return
    with np.errstate(invalid="ignore"):
        n_back = int(np.sum(d < 0))
        n_rep = int(np.sum(d == 0))
    if n_back or n_rep:
        # a Log built in memory: the estimator leaves out the samples that do not advance time
        run_max = np.maximum.accumulate(np.where(np.isfinite(t), t, -np.inf))
        behind = np.zeros(len(t), bool)
        behind[1:] = ~(t[1:] > run_max[:-1])
        bad |= behind
        findings.append(Finding("time", "doubtful",
                                f"time goes back {n_back} time(s) and repeats {n_rep} time(s): the "
                                f"{int(behind.sum())} samples that do not advance past the time already seen were "
                                f"left out and the estimate restarted after them; fix the log's clock", ("t",)))
    fwd = d[np.isfinite(d) & (d > 0)]
    if len(fwd) == 0:
        return
    period = float(np.median(fwd))
    bounds["sample_period_s"] = period
    bounds["rig_sample_time_s"] = ts
    ratio = period / ts
    for unit, f in _TIME_UNITS.items():
        if abs(math.log(ratio * f)) < math.log(PERIOD_FACTOR):
            bad[:] = True
            findings.append(Finding("time", "unusable",
                                    f"t advances {period:g} per sample where the rig samples every {ts:g} s: the "
                                    f"time column is in {unit}; set unit = \"{unit}\" under [time] in the channel "
                                    f"map (--map), or convert t to seconds", ("t",)))
            return
    if not 1.0 / PERIOD_FACTOR <= ratio <= PERIOD_FACTOR:
        findings.append(Finding("time", "doubtful",
                                f"the log's sample period is {period:.4g} s but the rig file's sample_time is "
                                f"{ts:g} s: the estimator's filters and gap detection assume the rig file's; "
                                f"check that the rig file belongs to this log", ("t",)))


def _check_rates(log, t, q_cols, rig, findings, bad, implausible, bounds):
    if len(t) < 3 or not q_cols:
        return
    s = rig.sensors
    vmax = max_joint_rate(rig)
    bounds["max_joint_rate_rad_s"] = vmax.tolist()
    dt = np.diff(t)
    with np.errstate(invalid="ignore", divide="ignore"):
        ok_dt = np.isfinite(dt) & (dt > 0)
        for c in q_cols:
            if c in implausible:
                continue
            i = int(c[1:]) - 1
            v = log.frame[c].to_numpy(float)
            dq = np.abs(np.diff(v))
            noise = (5.0 * math.sqrt(2.0) * s.angle_noise + s.angle_step) / dt
            fast = ok_dt & np.isfinite(dq) & (dq > 2.0 * vmax[i] * dt + noise * dt)
            steps = int(np.sum(ok_dt & np.isfinite(dq)))
            n_fast = int(fast.sum())
            if not steps or not n_fast:
                continue
            share = n_fast / steps
            what = (f"faster than joint {rig.joints[i].name} can move (twice the {vmax[i]:.3g} rad/s its pump, "
                    f"valve and actuator allow)")
            if share > RATE_SHARE:
                implausible.append(c)
                bad[:] = True
                findings.append(Finding("rate", "unusable",
                                        f"{c}: {share:.0%} of its steps are {what}: noise, or a wrong channel, unit "
                                        f"or clock; check the channel map and the rig file", (c,)))
            else:
                bad[1:] |= fast
                findings.append(Finding("rate", "doubtful",
                                        f"{c}: {n_fast} of {steps} steps are {what} and were left out: glitches of "
                                        f"the angle sensor; check it", (c,)))


def _check_pressures(log, rig, findings, bad, implausible, bounds):
    lo, hi = pressure_bounds(rig)
    h = rig.hydraulics
    bounds["pressure_range_pa"] = [lo, hi]
    cols = [c for c in log.frame.columns if re.fullmatch(r"p[ab]\d+", c)]
    sup = [c for c in ("ps",) if c in log.frame.columns]
    what = f"the pressure sensors' range [{lo / 1e5:.3g}, {hi / 1e5:.4g}] bar"
    # every finite chamber value, one column decoded at a time (a compact column gives a fresh
    # array: docs/reading.md), and the percentile of their magnitudes computed in place
    allv = np.empty(len(log) * len(cols))
    k = 0
    for c in cols:
        v = log.frame[c].to_numpy(float)
        v = v[np.isfinite(v)]
        allv[k:k + len(v)] = v
        k += len(v)
    allv = allv[:k]
    if len(allv):
        p99 = float(np.percentile(np.abs(allv), 99, overwrite_input=True))
        bounds["chamber_p99_pa"] = p99
        if p99 < WORKING_SHARE * h.supply_pressure:
            unit = _recognise_pressure(allv, lo, hi, h.supply_pressure)
            seen = (f"the chamber pressures' 99th percentile is {p99:.4g} Pa, below {WORKING_SHARE:.0%} of the "
                    f"rig's {h.supply_pressure / 1e5:g} bar supply")
            if unit:
                implausible.extend(cols)
                bad[:] = True
                findings.append(Finding("pressure", "unusable",
                                        f"{seen}, and read as {unit} they fit it: the log holds {unit}; set "
                                        f"unit = \"{unit}\" on the pressure channels of the channel map (--map)",
                                        tuple(cols)))
                return
            implausible.extend(cols)
            bad[:] = True
            findings.append(Finding("pressure", "unusable",
                                    f"{seen}: no moving arm works at that pressure; a wrong channel or unit, or "
                                    f"noise; check the channel map and the rig file", tuple(cols)))
            return
    for c in cols + sup:
        v = log.frame[c].to_numpy(float)
        out = _outside(v, lo, hi)
        if c in sup:  # the supply is not needed for estimating: report, do not reject samples
            share = out.sum() / max(np.isfinite(v).sum(), 1)
            if share:
                findings.append(Finding("pressure", "doubtful", f"{c}: {share:.1%} of the supply readings lie "
                                                                f"outside {what}; check its unit and sensor", (c,)))
            elif np.isfinite(v).any():
                _check_supply(c, v, rig, findings, bounds)
            continue
        _judge(c, v, out, (lo, hi), "pressure", rig, findings, bad, implausible, units={}, what=what)


def _check_supply(c, v, rig, findings, bounds):
    """The supply's median against the rig's: between half the relief setting (a pump that
    sags under flow) and the relief's full-flow pressure ``supply + pump_flow / relief_gain``
    plus 10 % and five sigma of the sensor noise."""
    h = rig.hydraulics
    top = 1.1 * (h.supply_pressure + h.pump_flow / h.relief_gain) + 5.0 * rig.sensors.pressure_noise
    med = float(np.nanmedian(v))
    bounds["supply_median_pa"] = med
    if not 0.5 * h.supply_pressure <= med <= top:
        findings.append(Finding("pressure", "doubtful",
                                f"{c}: the supply reads {med / 1e5:.4g} bar (median) where the rig file's relief "
                                f"valve opens at {h.supply_pressure / 1e5:g} bar: check that the rig file belongs "
                                f"to this machine", (c,)))


def repeat_probability(sigma: float, lsb: float) -> float:
    """The chance that two readings of one value agree, bit for bit.

    Two readings ``round((x + n_k) / lsb)``, ``n_k ~ N(0, sigma^2)`` independent and the value's
    phase against the steps uniform, agree with probability ``E[(1 - |d| / lsb)+]``,
    ``d = n_1 - n_2 ~ N(0, 2 sigma^2)``:
    ``2 [(Phi(a) - 1/2) - (phi(0) - phi(a)) / a]`` with ``a = lsb / (sigma sqrt 2)``
    (``lsb / (2 sqrt(pi) sigma)`` for noise well above a step, 1 for none).

    sigma : Pa (or any unit), 1 sigma; lsb : the resolution step, same unit
    """
    if sigma <= 0.0:
        return 1.0
    a = lsb / (sigma * math.sqrt(2.0))
    Phi = 0.5 * (1.0 + math.erf(a / math.sqrt(2.0)))
    phi0 = 1.0 / math.sqrt(2.0 * math.pi)
    phi = phi0 * math.exp(-0.5 * a * a)
    return min(1.0, max(0.0, 2.0 * ((Phi - 0.5) - (phi0 - phi) / a)))


def stuck_run_length(p: float, n: int, alarm: float = STUCK_FALSE_ALARM) -> int | None:
    """The shortest run of equal readings that ``n`` samples show with chance ``alarm`` at most
    when consecutive readings agree with probability ``p`` (about ``n (1 - p) p^(k-1)`` runs of
    ``k`` or more), or None when repeats are natural (``p`` above STUCK_MAX_REPEAT)."""
    if p > STUCK_MAX_REPEAT or n < 2:
        return None
    if p <= 0.0:
        return 2
    k = 1 + math.log(alarm / (n * (1.0 - p))) / math.log(p)
    return max(2, int(math.ceil(k)))


def _runs(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Starts and lengths of the runs of equal finite values of ``v``."""
    same = np.zeros(len(v), bool)
    with np.errstate(invalid="ignore"):
        same[1:] = v[1:] == v[:-1]  # NaN never equals: a gap ends a run
    starts = np.flatnonzero(~same)
    lengths = np.diff(np.append(starts, len(v)))
    return starts, lengths


def _check_stuck(log, rig, findings, bad, implausible, bounds):
    """Chamber channels that hold one reading while their joint moves (module notes)."""
    s = rig.sensors
    N = len(log)
    lsb = s.pressure_step
    p = repeat_probability(s.pressure_noise, lsb)
    k = stuck_run_length(p, N)
    bounds["pressure_repeat_probability"] = p
    bounds["stuck_run_samples"] = k
    if k is None or k > N:
        return
    rail = 5.0 * s.pressure_noise + lsb  # clipped at 0 or at full scale: repeats are natural there
    for c in log.frame.columns:
        m = re.fullmatch(r"p[ab](\d+)", c)
        if not m or c in implausible or f"q{m.group(1)}" not in log.frame.columns:
            continue
        i = int(m.group(1)) - 1
        if i >= rig.n:
            continue
        j = rig.joints[i]
        sweep = STUCK_MOTION_SHARE * (j.q_max - j.q_min)
        v = log.frame[c].to_numpy(float)
        q = log.frame[f"q{i + 1}"].to_numpy(float)
        starts, lengths = _runs(v)
        stuck = np.zeros(N, bool)
        for a, n in zip(starts[lengths >= k], lengths[lengths >= k]):
            x = v[a]
            if not np.isfinite(x) or x <= rail or x >= s.pressure_max - rail:
                continue
            qa = q[a:a + n]
            qa = qa[np.isfinite(qa)]
            if len(qa) and float(qa.max() - qa.min()) >= sweep:
                stuck[a:a + n] = True
        n_stuck = int(stuck.sum())
        if not n_stuck:
            continue
        n_fin = max(int(np.isfinite(v).sum()), 1)
        share = n_stuck / n_fin
        held = np.unique(v[stuck])
        value = f"{held[0] / 1e5:.4g} bar" if len(held) == 1 else f"{len(held)} values"
        seen = (f"{c}: {n_stuck} of {n_fin} readings ({share:.1%}) hold one reading ({value}) bit for bit "
                f"for {k} samples or more while joint {j.name} moves {math.degrees(sweep):.3g} deg or more "
                f"(the rig file's pressure noise makes such a run in one log of a thousand): a stuck sensor or "
                f"a dead channel")
        if share > IMPLAUSIBLE_SHARE:
            implausible.append(c)
            bad[:] = True
            findings.append(Finding("stuck", "unusable", f"{seen}; check the sensor, its wiring and the recorder",
                                    (c,)))
        else:
            bad |= stuck
            findings.append(Finding("stuck", "doubtful", f"{seen}; those samples were left out; check the sensor",
                                    (c,)))


def _recognise_pressure(v, lo, hi, supply):
    """The unit in which chamber pressures ``v`` (read as Pa) work like the rig's: all within
    the sensors' range and the 99th percentile between 10 % of the supply and full scale."""
    best = None
    for name, f in _PRESSURE_UNITS.items():
        x = v * f
        p99 = float(np.percentile(np.abs(x), 99))
        if np.mean((x >= lo) & (x <= hi)) >= 0.99 and 0.1 * supply <= p99 <= hi:
            d = abs(math.log(p99 / supply))
            if best is None or d < best[0]:
                best = (d, name)
    return best[1] if best else None
