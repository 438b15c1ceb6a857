"""PID controller (C1 of the paper) behind the Controller protocol.

Per joint, with e = q_d - q (rad) at each sample::

    u = kp e + ki I + kd de_f + kff qd_d,      saturated at +-u_max (V)

- ``I`` integrates e (rectangle rule at the sample spacing) with anti-windup: it is frozen
  while the output is saturated in the direction the error pushes, and clamped to
  ``|ki I| <= i_max``;
- ``de_f`` is the backward difference of e through a first-order low-pass of time constant
  ``deriv_tau`` (the angle sensors are quantised at 0.022 deg);
- ``qd_d`` is the reference velocity from the 3-point backward difference of the sampled
  q_d (exact for quadratics, second order), the velocity feed-forward that the docs/design.md
  independent simulator used.

The controller sees only :class:`~hydrolog.control.base.Sample` (what a log records) and is
deterministic, so replaying a log reproduces its commands.  A sample with a NaN angle or
reference (a dropout) holds the previous command and leaves the state untouched.

Gain sets (both per joint 1..4):

- :data:`PAPER_GAINS`, section 5.2: kp = [10, 14, 44, 6] V/rad, ki = [2, 2.5, 1.5, 4] V/(rad s),
  kd = [0.5, 0.3, 0.5, 1] V s/rad, no feed-forward.  On the simulated lab4dof rig these are
  far too soft (about 0.1 rad/s per volt at the valves: a loop bandwidth near 1 rad/s);
  on paper_p2p with 5 kg they leave max |e| of 5-17 deg.
- the retuned set for the simulated rig, read from ``recipes/controllers/pid.toml``
  (:func:`load_pid_gains`): kp = [60, 110, 90, 70] V/rad, ki = [20, 40, 30, 25] V/(rad s),
  kd as the paper, kff = [5, 11, 9, 7] V s/rad; on paper_p2p with 5 kg, max |e| of 0.19-0.29
  deg.  The file says how they were chosen and what they reached.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from hydrolog.control.tuning import derive_pid
from hydrolog.errors import ConfigError
from hydrolog.recipes import default, read_toml


@dataclass(frozen=True)
class PIDGains:
    """PID gains per joint, each a tuple of 4.

    kp : V/rad;  ki : V/(rad s);  kd : V s/rad;  kff : V s/rad (on the reference velocity);
    i_max : V (bound of the integral's contribution);  deriv_tau : s (derivative low-pass)
    """

    kp: tuple[float, ...]
    ki: tuple[float, ...]
    kd: tuple[float, ...]
    kff: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    i_max: tuple[float, ...] = (5.0, 5.0, 5.0, 5.0)
    deriv_tau: float = 0.05


#: section 5.2 of the paper (C1 on the authors' rig)
PAPER_GAINS = PIDGains(kp=(10.0, 14.0, 44.0, 6.0), ki=(2.0, 2.5, 1.5, 4.0), kd=(0.5, 0.3, 0.5, 1.0))

#: where the retuned gains live
PID_TOML = default("controllers", "pid")


def gains_from_dict(d: dict, path: str = "pid gains") -> PIDGains:
    """PIDGains from a TOML table, naming a bad or unknown key."""
    known = {f.name for f in fields(PIDGains)}
    unknown = sorted(set(d) - known)
    if unknown:
        raise ConfigError(f"{path}: unknown key '{unknown[0]}' (known: {', '.join(sorted(known))})")
    kw = {}
    for f in fields(PIDGains):
        if f.name not in d:
            if f.name in ("kp", "ki", "kd"):
                raise ConfigError(f"{path}: missing key '{f.name}'")
            continue
        v = d[f.name]
        if f.name == "deriv_tau":
            if isinstance(v, bool) or not isinstance(v, (int, float)) or v < 0:
                raise ConfigError(f"{path}: '{f.name}' must be a number >= 0, got {v!r}")
            kw[f.name] = float(v)
            continue
        if (not isinstance(v, list) or len(v) != 4
                or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in v)):
            raise ConfigError(f"{path}: '{f.name}' must be a list of 4 numbers, got {v!r}")
        kw[f.name] = tuple(float(x) for x in v)
    return PIDGains(**kw)


def pid_file_rig(path=None) -> str:
    """The rig (its ``name``) a pid TOML file's gains were tuned on (its top-level ``rig``), "" if none."""
    data, p = read_toml(path if path else PID_TOML, "controllers", "PID gains file")
    name = data.get("rig", "")
    if not isinstance(name, str):
        raise ConfigError(f"{p}: 'rig' must be the name of the rig the gains were tuned on, got {name!r}")
    return name


def derived_pid_gains(rig) -> PIDGains:
    """C1 gains derived from ``rig``'s file (hydrolog.control.tuning.derive_pid, docs/tuning.md)."""
    d = derive_pid(rig)
    return PIDGains(kp=d.kp, ki=d.ki, kd=d.kd, kff=d.kff, i_max=d.i_max, deriv_tau=d.deriv_tau)


def load_pid_gains(path=None, table: str = "retuned") -> PIDGains:
    """Read gain set ``table`` (``retuned`` or ``paper``) from a pid TOML file."""
    data, p = read_toml(path if path else "pid", "controllers", "PID gains file")
    if table not in data or not isinstance(data[table], dict):
        raise ConfigError(f"{p}: no table [{table}] (have: {', '.join(k for k in data if isinstance(data[k], dict))})")
    return gains_from_dict(data[table], f"{p} [{table}]")


# ---------------------------------------------------------------- the textbook step


@dataclass(frozen=True)
class PIDState:
    """t : s of the last sample (None before the first);  e : rad;  integral : rad s;
    de : rad/s (filtered);  qref_hist : shape (2, n), rad (two previous references);
    t_hist : shape (2,), s;  u : V (last command)."""

    t: float | None
    e: np.ndarray
    integral: np.ndarray
    de: np.ndarray
    qref_hist: np.ndarray
    t_hist: np.ndarray
    u: np.ndarray
    n_seen: int = 0


def initial_state(n: int = 4) -> PIDState:
    z = np.zeros(n)
    return PIDState(t=None, e=z, integral=z, de=z, qref_hist=np.zeros((2, n)), t_hist=np.zeros(2),
                    u=z, n_seen=0)


def reference_velocity(t, qref, t_hist, qref_hist, n_seen):
    """qd_d at ``t`` from the samples seen so far: 3-point backward difference on any spacing
    (derivative of the parabola through the last three), 2-point with two, 0 with one.

    t : s;  qref : shape (n,), rad;  t_hist, qref_hist : the two previous (older first)
    """
    if n_seen == 0:
        return np.zeros_like(qref)
    t1, q1 = t_hist[1], qref_hist[1]
    if n_seen == 1:
        return (qref - q1) / (t - t1)
    t0, q0 = t_hist[0], qref_hist[0]
    h1, h0 = t - t1, t1 - t0
    # derivative at t of the parabola through (t0, q0), (t1, q1), (t, qref)
    return (qref - q1) / h1 + (qref - q1) / (h1 + h0) - (q1 - q0) / h0 * h1 / (h1 + h0)


def pid_step(g: PIDGains, u_max, st: PIDState, t: float, q, qref):
    """One PID step.

    Parameters
    ----------
    g : PIDGains;  u_max : ndarray, shape (n,), V
    st : PIDState (from the previous step, or :func:`initial_state`)
    t : s;  q, qref : ndarray, shape (n,), rad

    Returns
    -------
    u : ndarray, shape (n,), V;  PIDState;  dict of internal signals
    """
    q = np.asarray(q, float)
    qref = np.asarray(qref, float)
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qref)) and np.isfinite(t)):
        return st.u, st, {"held": True}
    kp, ki, kd = np.asarray(g.kp), np.asarray(g.ki), np.asarray(g.kd)
    kff, i_max = np.asarray(g.kff), np.asarray(g.i_max)
    e = qref - q
    if st.t is None or not t > st.t:  # the first sample, or a repeated time stamp
        dt, de, qd_ref = 0.0, st.de, np.zeros_like(e)
    else:
        dt = t - st.t
        de_raw = (e - st.e) / dt
        a = dt / (g.deriv_tau + dt)
        de = st.de + a * (de_raw - st.de)
        qd_ref = reference_velocity(t, qref, st.t_hist, st.qref_hist, min(st.n_seen, 2))
    u_free = kp * e + ki * st.integral + kd * de + kff * qd_ref
    # anti-windup: integrate unless saturated with the error pushing further out
    pushing_out = (np.abs(u_free) >= u_max) & (np.sign(e) == np.sign(u_free))
    integral = np.where(pushing_out, st.integral, st.integral + e * dt)
    with np.errstate(divide="ignore", invalid="ignore"):
        i_lim = np.where(ki > 0, i_max / np.where(ki > 0, ki, 1.0), 0.0)
    integral = np.clip(integral, -i_lim, i_lim)
    u_free = kp * e + ki * integral + kd * de + kff * qd_ref
    u = np.clip(u_free, -u_max, u_max)
    if st.t is not None and t > st.t:
        qref_hist = np.vstack([st.qref_hist[1], qref])
        t_hist = np.array([st.t_hist[1], t])
        n_seen = st.n_seen + 1
    elif st.t is None:
        qref_hist = np.vstack([st.qref_hist[1], qref])
        t_hist = np.array([st.t_hist[1], t])
        n_seen = 1
    else:
        qref_hist, t_hist, n_seen = st.qref_hist, st.t_hist, st.n_seen
    new = PIDState(t=float(t), e=e, integral=integral, de=de, qref_hist=qref_hist, t_hist=t_hist,
                   u=u, n_seen=n_seen)
    return u, new, {"e": e, "integral": integral, "de": de, "qd_ref": qd_ref,
                    "saturated": np.abs(u_free) > u_max, "held": False}


# ---------------------------------------------------------------- the stateful controller


class PIDController:
    """C1 behind the Controller protocol: ``reset()``, ``step(sample) -> u``, ``diagnostics()``.

    Parameters
    ----------
    gains : PIDGains
    u_max : ndarray, shape (n,), V (the valves' saturation)
    """

    name = "pid"

    def __init__(self, gains: PIDGains, u_max):
        self.gains = gains
        self.u_max = np.asarray(u_max, float)
        self.reset()

    def reset(self) -> None:
        self._state = initial_state(len(self.u_max))
        self._diag: dict = {}

    def step(self, sample) -> np.ndarray:
        u, self._state, self._diag = pid_step(self.gains, self.u_max, self._state, sample.t,
                                              sample.q, sample.qref)
        return u.copy()

    def diagnostics(self) -> dict:
        return dict(self._diag)


def make_pid(rig, gains: PIDGains | str | None = None, gains_file=None, **overrides) -> PIDController:
    """The PID controller for ``rig``.

    Parameters
    ----------
    rig : Rig
    gains : PIDGains, ``"retuned"``, ``"paper"`` or ``"derived"`` (from the rig file:
        :func:`derived_pid_gains`).  Default: the file's [retuned] table on the rig the file names
        (its top-level ``rig``; recipes/controllers/pid.toml names lab4dof), the derived set on any
        other rig (docs/tuning.md)
    gains_file : path of another pid TOML (its [retuned] or [paper] table)
    overrides : fields of PIDGains to replace (e.g. ``kp=(...)``)
    """
    if gains is None:
        tuned_on = pid_file_rig(gains_file)
        gains = "derived" if tuned_on and tuned_on != rig.name else "retuned"
    if isinstance(gains, str):
        if gains == "derived":
            g = derived_pid_gains(rig)
        elif gains == "paper" and gains_file is None:
            g = PAPER_GAINS
        else:
            g = load_pid_gains(gains_file, gains)
    elif isinstance(gains, PIDGains):
        g = gains
    else:
        raise ConfigError(f"pid: 'gains' must be a PIDGains, 'retuned', 'paper' or 'derived', got {gains!r}")
    if overrides:
        bad = sorted(set(overrides) - {f.name for f in fields(PIDGains)})
        if bad:
            raise ConfigError(f"pid: unknown option '{bad[0]}'")
        g = replace(g, **{k: (tuple(float(x) for x in v) if k != "deriv_tau" else float(v))
                          for k, v in overrides.items()})
    return PIDController(g, [j.valve.u_max for j in rig.joints])
