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

from hydrolog.compiled import jit, jitable
from hydrolog.control.gains import PIDGains
from hydrolog.control.tuning import derive_pid
from hydrolog.errors import ConfigError
from hydrolog.recipes import default, read_toml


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
    return derive_pid(rig).gains


def load_pid_gains(path=None, table: str = "retuned") -> PIDGains:
    """Read gain set ``table`` (``retuned`` or ``paper``) from a pid TOML file."""
    data, p = read_toml(path if path else "pid", "controllers", "PID gains file")
    if table not in data or not isinstance(data[table], dict):
        raise ConfigError(f"{p}: no table [{table}] (have: {', '.join(k for k in data if isinstance(data[k], dict))})")
    return gains_from_dict(data[table], f"{p} [{table}]")


# ---------------------------------------------------------------- the step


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


@jitable
def reference_velocity_of(t, qref, t1, q1, t0, q0, n_seen):
    """qd_d at ``t`` from the samples seen so far, elementwise (arrays or floats): 3-point
    backward difference on any spacing (derivative of the parabola through the last three),
    2-point with two, 0 with one.

    t, t1, t0 : s (now, the previous sample, the one before);  qref, q1, q0 : rad at those times
    """
    if n_seen == 0:
        return 0.0 * qref
    if n_seen == 1:
        return (qref - q1) / (t - t1)
    h1, h0 = t - t1, t1 - t0
    # derivative at t of the parabola through (t0, q0), (t1, q1), (t, qref)
    return (qref - q1) / h1 + (qref - q1) / (h1 + h0) - (q1 - q0) / h0 * h1 / (h1 + h0)


#: rows of the gains array ``gk`` (:func:`pack_gains`), each over the joints
GK = ("kp", "ki", "kd", "kff", "i_max", "u_max")
#: rows of the diagnostics array (:func:`pid_core`'s ``diag``)
PID_DIAG = ("e", "integral", "de", "qd_ref", "saturated")
#: the state vector ``sv`` (:func:`pack_state`): t (s), samples seen, t_hist (2, s), then over the
#: joints e, integral, de, qref_hist (2 rows) and u
SV_HEAD = 4
_SV_E, _SV_I, _SV_DE, _SV_Q0, _SV_Q1, _SV_U = range(6)


def pack_gains(g: PIDGains, u_max) -> np.ndarray:
    """The gains as :func:`pid_core` takes them: shape (len(GK), n), rows :data:`GK`."""
    return np.ascontiguousarray([np.asarray(g.kp, float), g.ki, g.kd, g.kff, g.i_max,
                                 np.asarray(u_max, float)], dtype=float)


def pack_state(st: PIDState) -> np.ndarray:
    """A :class:`PIDState` as :func:`pid_core`'s state vector, shape (SV_HEAD + 6 n,)."""
    head = [np.nan if st.t is None else st.t, st.n_seen, st.t_hist[0], st.t_hist[1]]
    return np.concatenate([head, st.e, st.integral, st.de, st.qref_hist[0], st.qref_hist[1], st.u]).astype(float)


def unpack_state(sv: np.ndarray) -> PIDState:
    """The :class:`PIDState` of a state vector (copies)."""
    n = (len(sv) - SV_HEAD) // 6
    b = sv[SV_HEAD:].reshape(6, n).copy()
    n_seen = int(sv[1])
    return PIDState(t=None if n_seen == 0 else float(sv[0]), e=b[_SV_E], integral=b[_SV_I], de=b[_SV_DE],
                    qref_hist=b[_SV_Q0:_SV_Q1 + 1].copy(), t_hist=sv[2:4].copy(), u=b[_SV_U], n_seen=n_seen)


@jit
def pid_core(gk, deriv_tau, sv, t, q, qref, u, diag):
    """One PID step in place, on floats per joint (the module's law).

    Parameters
    ----------
    gk : ndarray, shape (len(GK), n): kp, ki, kd, kff, i_max, u_max (:func:`pack_gains`)
    deriv_tau : s;  sv : state vector (:func:`pack_state`), updated
    t : s;  q, qref : ndarray, shape (n,), rad
    u : ndarray, shape (n,), receives the command, V
    diag : ndarray, shape (len(PID_DIAG), n), receives e, integral, de, qd_ref and saturated (0/1)

    Returns
    -------
    True when the sample was held (a NaN angle, reference or time: ``u`` the last command,
    state and ``diag`` untouched), else False.
    """
    n = q.shape[0]
    ok = np.isfinite(t)
    for i in range(n):
        if not (np.isfinite(q[i]) and np.isfinite(qref[i])):
            ok = False
    H = SV_HEAD
    if not ok:
        for i in range(n):
            u[i] = sv[H + _SV_U * n + i]
        return True
    n_seen = sv[1]
    first = n_seen == 0.0
    fresh = (not first) and t > sv[0]  # not the first sample, nor a repeated time stamp
    dt = t - sv[0] if fresh else 0.0
    a = dt / (deriv_tau + dt) if fresh else 0.0
    ns = n_seen if n_seen < 2.0 else 2.0
    t1, t0 = sv[3], sv[2]
    for i in range(n):
        kp, ki, kd, kff, i_max, u_max = gk[0, i], gk[1, i], gk[2, i], gk[3, i], gk[4, i], gk[5, i]
        e_old = sv[H + _SV_E * n + i]
        de_old = sv[H + _SV_DE * n + i]
        i_old = sv[H + _SV_I * n + i]
        q1, q0 = sv[H + _SV_Q1 * n + i], sv[H + _SV_Q0 * n + i]
        e = qref[i] - q[i]
        if fresh:
            de_raw = (e - e_old) / dt
            de = de_old + a * (de_raw - de_old)
            qd_ref = reference_velocity_of(t, qref[i], t1, q1, t0, q0, ns)
        else:
            de = de_old
            qd_ref = 0.0
        u_free = kp * e + ki * i_old + kd * de + kff * qd_ref
        # anti-windup: integrate unless saturated with the error pushing further out
        pushing_out = abs(u_free) >= u_max and np.sign(e) == np.sign(u_free)
        integral = i_old if pushing_out else i_old + e * dt
        i_lim = i_max / ki if ki > 0 else 0.0
        integral = min(max(integral, -i_lim), i_lim)
        u_free = kp * e + ki * integral + kd * de + kff * qd_ref
        ui = min(max(u_free, -u_max), u_max)
        u[i] = ui
        sv[H + _SV_E * n + i] = e
        sv[H + _SV_I * n + i] = integral
        sv[H + _SV_DE * n + i] = de
        sv[H + _SV_U * n + i] = ui
        if fresh or first:
            sv[H + _SV_Q0 * n + i] = q1
            sv[H + _SV_Q1 * n + i] = qref[i]
        diag[0, i] = e
        diag[1, i] = integral
        diag[2, i] = de
        diag[3, i] = qd_ref
        diag[4, i] = 1.0 if abs(u_free) > u_max else 0.0
    if fresh or first:
        sv[2] = t1
        sv[3] = t
        sv[1] = n_seen + 1.0
    sv[0] = t
    return False


def _diag_dict(diag) -> dict:
    out = {k: diag[i].copy() for i, k in enumerate(PID_DIAG)}
    out["saturated"] = out["saturated"] > 0.5
    out["held"] = False
    return out


def pid_step(g: PIDGains, u_max, st: PIDState, t: float, q, qref):
    """One PID step as a pure function of the state (:func:`pid_core`).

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
    sv = pack_state(st)
    u = np.empty(len(q))
    diag = np.zeros((len(PID_DIAG), len(q)))
    if pid_core(pack_gains(g, u_max), float(g.deriv_tau), sv, float(t), q, np.asarray(qref, float), u, diag):
        return st.u, st, {"held": True}
    return u, unpack_state(sv), _diag_dict(diag)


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
        self._gk = pack_gains(gains, self.u_max)
        self._tau = float(gains.deriv_tau)
        self.reset()

    def reset(self) -> None:
        n = len(self.u_max)
        self._sv = pack_state(initial_state(n))
        self._u = np.zeros(n)
        self._dg = np.zeros((len(PID_DIAG), n))
        self._held = None  # no step yet

    def step(self, sample) -> np.ndarray:
        u = np.empty(len(self.u_max))
        self._held = pid_core(self._gk, self._tau, self._sv, float(sample.t), np.asarray(sample.q, float),
                              np.asarray(sample.qref, float), u, self._dg)
        return u

    def diagnostics(self) -> dict:
        if self._held is None:
            return {}
        return {"held": True} if self._held else _diag_dict(self._dg)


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
