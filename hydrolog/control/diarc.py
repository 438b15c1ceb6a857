"""DIARC (C2) and DIARC without payload compensation (C3): the backstepping design of section 3.1.

One sample period of the controller, in the paper's notation (eq. numbers beside the code):

(the law itself runs in :mod:`hydrolog.control.law`, one source compiled by numba or run as
plain Python; this module holds the configuration, the estimator and the state around it)

Step I (eq. 10-17)
    Z1 = q - q_d;  qd_eq = qd_d - k1 Z1;  Z2 = qd - qd_eq;  qdd_eq = qdd_d - k1 (qd - qd_d)
    phi_1m^T theta = M qdd_eq + C(q, qd) qd_eq + G + Fc s(qd) + Fv qd + off     (eq. 13;
        the kernel's columns at (q, qd, qdd_eq, qd_c=qd_eq) with s(qd) as tanh(qd_eq / eps))
    F_Ld = F_Lda1 + F_Lda2 + F_Lds1 + F_Lds2 with                               (eq. 15, 24, 29)
        F_Lda1 = mu^-1 phi_1m^T theta_hat, F_Lda2 = -mu^-1 d1_hat,
        F_Lds1 = -k2 mu^-1 Z2,             F_Lds2 = -mu^-1 k2s1 Z2
Step II (eq. 18-22)
    Z3 = F_L - F_Ld, F_L = pa A_a - pb A_b from the measured pressures         (eq. 16, 2)
    dF_Ldc = dF_Ld/dq qd + dF_Ld/dqd qdd_hat + dF_Ld/dt                          (eq. 19)
        one central difference of F_Ld along the motion (q + h qd, qd + h qdd_hat, t + h),
        the reference moved along its own Taylor expansion; theta_hat and d1_hat held
        (their rates are the incalculable part of eq. 19).
    phi_2m^T theta_hat = -(A_a/V_a + A_b/V_b) C_l (pa - pb) - theta2 dF_Ldc   (eq. 8, 20:
        the piston leakage of the rig file and the calculable part of theta2 F_Ld')
    Q_Ld = Q_Lda1 + Q_Lda2 + Q_Lds1 + Q_Lds2 with                               (eq. 21, 24, 29)
        Q_Lda1 = A_O mu qd - phi_2m^T theta_hat + Y_Q,  Y_Q = -mu Z2 omega1/omega2,
        Q_Lda2 = -d2_hat,  Q_Lds1 = -(k3/theta2max) Z3,  Q_Lds2 = -k2s2 Z3
    d_i_hat' = Proj(gamma_i Z_{i+1}) integrated over the sample time           (eq. 25)
    U_v = inverse of eq. 5 (hydrolog.model.hydraulics.valve_voltage), saturated at +-u_max.

Smooth start (not in the paper): until the estimator has learnt from its first block (its
filters' warm-up, ~0.5 s) C2 takes m_t from the static torque balance of the samples so far
(:func:`static_payload`, eq. 2 and 7 at rest) rather than the estimator's initial 0, so that a
payload already in the gripper does not make the arm sag at start-up (``start_seed``).
The control law takes theta_hat projected onto the box Omega_theta that eq. 29's theta_M assumes
(:func:`project_theta`, ``project_theta``): friction read from a single move stays within
+-theta_max_scale of the model rig's, the payload within [0, payload_max].

The indirect part: theta_hat (payload, link masses, friction, offsets: ``rig.arm.param_names``)
is the attribute of one :class:`hydrolog.estimation.PayloadEstimator` fed the same samples
(with ``use_estimator = false``, the rig file's theta with no payload, behind the same
:class:`hydrolog.step.Estimator` interface).
C3 (section 4, 5.2) is the same controller, gains, bounds and projection with theta_1 = m_t = 0:
held at 0 in the control law, and (``c3_estimator = "paper"``, the default) in its estimator too, whose
other parameters then adapt without the payload, as "theta_1 = 0 and other coefficients and the
initial values of parameter estimation the same as C2" reads (docs/tuning.md).

The controller sees only :class:`hydrolog.step.Sample`: velocities come from a
deterministic alpha-beta-gamma tracker and the reference derivatives from a polynomial fit
(hydrolog.control.filters), so replaying a log gives back its commands.

Where the paper is silent or its units do not close, the choices are: s(qd) = tanh(qd_eq/eps)
(the measured velocity's sign chatters at 25 ms); F_Lds2 carries mu^-1 like F_Lds1 so that
k2s1 is a torque gain; k3 is given as a rate (see recipes/controllers/diarc.toml); the
projection of eq. 25 acts per joint (diagonal gamma_i, per-joint bound d_iM).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hydrolog import recipes
from hydrolog.control import law
from hydrolog.control.filters import FadingMemoryFilter, ReferenceDifferentiator
from hydrolog.control.gains import GAIN_NAMES, DiarcGains
from hydrolog.control.law import project_d, robust_gain, step_one, valve_command, virtual_flow, virtual_force
from hydrolog.control.tuning import derive_diarc
from hydrolog.control.valve_lag import ValveLagCompensator
from hydrolog.errors import ConfigError, ControlError
from hydrolog.estimation import PayloadEstimator, load_estimator_config
from hydrolog.model import hydraulics as hyd
from hydrolog.model.kernel import THETA
from hydrolog.rig import Rig, load_rig
from hydrolog.step import Estimator, Sample, warm_up

#: the law's elementwise pieces (hydrolog.control.law), named here as the controller's
__all__ = ["DiarcConfig", "DiarcController", "DiarcGains", "load_diarc_config", "make_diarc",
           "make_diarc_noload", "project_d", "project_theta", "robust_gain", "static_payload",
           "step_one", "valve_command", "virtual_flow", "virtual_force"]
#: the packaged gains file (``load_diarc_config()`` looks the name ``diarc`` up on the recipe path)
DEFAULT_CONFIG = recipes.default("controllers", "diarc")
N = 4


# ================================================================= configuration


@dataclass(frozen=True)
class DiarcConfig:
    """Everything the DIARC controller is tuned by (read by :func:`load_diarc_config`)."""

    gain_set: str
    gains: DiarcGains
    sets: tuple[tuple[str, DiarcGains], ...]
    omega_ratio: tuple[float, ...] = (1.0,) * N
    d1_max: tuple[float, ...] = (20.0, 40.0, 25.0, 10.0)
    d2_max: tuple[float, ...] = (2e-4, 2e-4, 2e-4, 1e-4)
    eta1: float = 2e4
    eta2: float = 1e-2
    nu1: tuple[float, ...] = (1.0,) * N
    nu2: tuple[float, ...] = (1e-5,) * N
    theta_max_scale: float = 0.3
    beta_min_ratio: float = 0.7
    velocity_bandwidth: float = 25.0
    reference_window: int = 5
    coulomb_velocity: float = 0.02
    fd_step: float = 1e-4
    use_estimator: bool = True
    #: C3's indirect part. "paper" (section 5.2: "theta_1 = 0 and ... the initial values of parameter
    #: estimation the same as C2"): the estimator runs with the payload held at its initial 0 (its
    #: prior variance PAYLOAD_HELD_P0), so the other estimated parameters (friction) adapt without
    #: it, as in the paper.  "joint": C2's estimator as it stands, the payload it finds dropped in
    #: the control law only (what hydrolog's C3 was before; docs/tuning.md gives both figures).
    c3_estimator: str = "paper"
    deadband_comp: float = 0.0
    deadband_width: float = 0.02
    #: tau_v / tau_f of the valve-lag compensation (hydrolog.control.valve_lag: each spool driven as a
    #: lag tau_f = tau_v / valve_lead would move, tau_v the rig file's valve.time_constant); 1: the
    #: law's command is sent as it is (the paper's, and the hand-tuned sets').  Derived sets: tuning.N_LEAD
    valve_lead: float = 1.0
    start_seed: bool = True
    project_theta: bool = True
    source: str = ""
    #: the rig (its ``name``) the file's gain sets were tuned on; "" for a set meant for any rig.
    #: On another rig the controller derives its gains from that rig's file instead
    #: (:func:`for_rig`, docs/tuning.md)
    rig: str = ""

    def with_derived(self, rig, raise_free_zero: bool = True, tuned=None) -> "DiarcConfig":
        """The same config with the gains, the bounds, the velocity tracker's bandwidth, the valve-lag
        compensation and the valve-deadband inverse derived from ``rig``'s file (gain set ``derived``:
        hydrolog.control.tuning.derive_diarc, docs/tuning.md; a file that states no valve overlap
        keeps this config's ``deadband_comp``); ``raise_free_zero`` as derive_diarc's.  ``tuned``: that
        derivation already made (``derive_diarc(rig, self.beta_min_ratio, raise_free_zero)``), so
        that a caller that needs it too does not derive twice."""
        g = tuned if tuned is not None else derive_diarc(rig, self.beta_min_ratio, raise_free_zero)
        sets = tuple((k, v) for k, v in self.sets if k != "derived") + (("derived", g.gains),)
        db = self.deadband_comp if g.deadband_comp is None else g.deadband_comp
        return dataclasses.replace(self, gain_set="derived", gains=g.gains, sets=sets, d1_max=g.d1_max,
                                   d2_max=g.d2_max, velocity_bandwidth=g.velocity_bandwidth, deadband_comp=db,
                                   valve_lead=g.valve_lead, rig=rig.name)

    def for_rig(self, rig, gain_set: str | None = None) -> "DiarcConfig":
        """The config the controller runs on ``rig``.

        ``gain_set`` named: that set (``derived`` without such a table in the file: derived from
        ``rig``).  Otherwise the file's own set when the file names no rig or names this one
        (``rig = "..."`` at its top, compared with the rig file's ``name``); on any other rig
        the set derived from ``rig``'s file, since a hand-tuned set does not carry over.
        """
        if gain_set is not None:
            if gain_set == "derived" and "derived" not in dict(self.sets):
                return self.with_derived(rig)
            return self.with_gain_set(gain_set)
        if self.rig and self.rig != rig.name:
            return self.with_derived(rig)
        return self

    def with_gain_set(self, name: str) -> "DiarcConfig":
        """The same config with gain set ``name`` (``table1`` or ``retuned``)."""
        sets = dict(self.sets)
        if name not in sets:
            raise ConfigError(f"{self.source or 'diarc config'}: no gain set '{name}'; "
                              f"have {', '.join(sets)}")
        return dataclasses.replace(self, gain_set=name, gains=sets[name])


_VEC = GAIN_NAMES
_COMMON_VEC = ("omega_ratio", "d1_max", "d2_max", "nu1", "nu2")
_COMMON_FLOAT = ("eta1", "deadband_width", "eta2", "theta_max_scale", "beta_min_ratio",
                 "velocity_bandwidth", "coulomb_velocity", "fd_step")


def _vector(tab, key, where, path):
    v = tab.get(key)
    if v is None:
        raise ConfigError(f"{path}: missing key '{where}.{key}'")
    if (not isinstance(v, list) or len(v) != N
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)):
        raise ConfigError(f"{path}: '{where}.{key}' must be a list of {N} numbers, got {v!r}")
    if not all(float(x) > 0 and math.isfinite(float(x)) for x in v):
        raise ConfigError(f"{path}: '{where}.{key}' must be positive, got {v!r}")
    return tuple(float(x) for x in v)


def load_diarc_config(path=None) -> DiarcConfig:
    """Read the DIARC gains and settings (default: recipes/controllers/diarc.toml).

    Raises
    ------
    ConfigError
        Missing file, bad TOML, a missing or malformed key (named in the message).
    """
    data, p = recipes.read_toml(path if path is not None else "diarc", "controllers", "controller config")
    name = data.get("gains", "retuned")
    tuned_on = data.get("rig", "")
    if not isinstance(tuned_on, str):
        raise ConfigError(f"{p}: 'rig' must be the name of the rig the gains were tuned on, got {tuned_on!r}")
    sets = []
    for key, tab in data.items():
        if isinstance(tab, dict) and key != "common":
            unknown = sorted(set(tab) - set(_VEC))
            if unknown:
                raise ConfigError(f"{p}: unknown key '{key}.{unknown[0]}'")
            sets.append((key, DiarcGains(**{k: _vector(tab, k, key, p) for k in _VEC})))
    if not sets:
        raise ConfigError(f"{p}: no gain set (a table with {', '.join(_VEC)})")
    common = data.get("common", {})
    if not isinstance(common, dict):
        raise ConfigError(f"{p}: 'common' must be a table")
    fields = {f.name for f in dataclasses.fields(DiarcConfig)}
    unknown = sorted(set(common) - fields)
    if unknown:
        raise ConfigError(f"{p}: unknown key 'common.{unknown[0]}'")
    kw = {}
    for k, v in common.items():
        if k in _COMMON_VEC:
            kw[k] = _vector(common, k, "common", p)
        elif k in _COMMON_FLOAT:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not float(v) > 0:
                raise ConfigError(f"{p}: 'common.{k}' must be a positive number, got {v!r}")
            kw[k] = float(v)
        elif k == "deadband_comp":
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 <= float(v) < 1:
                raise ConfigError(f"{p}: 'common.deadband_comp' must be a voltage in [0, 1) V, got {v!r}")
            kw[k] = float(v)
        elif k == "valve_lead":
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 1 <= float(v) < math.inf:
                raise ConfigError(f"{p}: 'common.valve_lead' must be a number >= 1 (1: no compensation), got {v!r}")
            kw[k] = float(v)
        elif k == "reference_window":
            if isinstance(v, bool) or not isinstance(v, int) or v < 2:
                raise ConfigError(f"{p}: 'common.reference_window' must be an integer >= 2")
            kw[k] = v
        elif k == "c3_estimator":
            if v not in ("paper", "joint"):
                raise ConfigError(f"{p}: 'common.c3_estimator' must be \"paper\" or \"joint\", got {v!r}")
            kw[k] = v
        elif k in ("use_estimator", "start_seed", "project_theta"):
            if not isinstance(v, bool):
                raise ConfigError(f"{p}: 'common.{k}' must be true or false")
            kw[k] = v
    if "rig" in common:
        raise ConfigError(f"{p}: 'rig' belongs at the top of the file, not in [common]")
    cfg = DiarcConfig(gain_set=sets[0][0], gains=sets[0][1], sets=tuple(sets), source=str(p), rig=tuned_on, **kw)
    return cfg.with_gain_set(name) if isinstance(name, str) else cfg


# ================================================================= plain functions


def project_theta(theta, lo, hi):
    """theta_hat onto the box Omega_theta = [lo, hi] the design assumes (shape (17,) each).

    The robust terms of eq. 29 bound |phi^T theta~| with theta_M; an estimate outside the box
    (friction read from a single move, say) would leave that bound, so the control law takes
    the nearest point of the box.  The estimator itself is not changed.
    """
    return np.minimum(np.maximum(np.asarray(theta, float), lo), hi)


def static_payload(arm, acts, q, pa, pb, theta, weights, m_max):
    """The payload that balances the measured torques at rest (eq. 2, 7 with qd = qdd = 0), kg.

    Weighted least squares on the payload column alone, the other parameters from ``theta``:
    m_s = sum_j w_j^2 y_j (tau_j - phi_j^T theta|m_t=0) / sum_j w_j^2 y_j^2 with y = the
    payload's gravity column, clipped to [0, m_max].  (Coulomb friction drops out at rest:
    s(0) = 0; static friction the model lacks is the error of this figure.)

    Parameters
    ----------
    q : (4,) rad; pa, pb : (4,) Pa; theta : (17,) in arm.param_names order
    weights : (4,) 1/(N m), row weights (the estimator's 1/torque_scale); m_max : kg
    """
    Y = arm.regressor(q, np.zeros(4), np.zeros(4))  # eq. 7 at rest: gravity and offsets
    th = np.array(theta, float)
    th[THETA.payload] = 0.0
    r = acts.torque(q, pa, pb) - Y @ th  # eq. 2: tau = mu F_L, minus what the links need
    w2 = np.asarray(weights, float) ** 2
    g = Y[:, THETA.payload]
    den = float(np.sum(w2 * g * g))
    if not den > 0:
        return 0.0
    return float(np.clip(np.sum(w2 * g * r) / den, 0.0, m_max))


# ================================================================= the controller


def _fixed_theta_source(rig):
    class _Fixed:
        """Stand-in for the payload estimator (a :class:`hydrolog.step.Estimator`): the rig
        file's theta, no payload, no interval, no excitation figure, nothing learnt."""

        def __init__(self):
            self.reset()

        def reset(self):
            self.theta_hat = rig.arm.theta(0.0)
            self.m_hat = 0.0
            self.ci95 = (float("nan"), float("nan"))
            self.excitation = float("nan")
            self.events = []

        def update(self, sample):
            return None

        def finish(self):
            return None

    return _Fixed()


#: kg^2: the payload's prior variance in C3's estimator with ``c3_estimator = "paper"``: the payload
#: stays at its initial 0 (moves < 1e-3 kg) while RLS adapts the other parameters, i.e. theta_1 = 0
#: in the estimation as well as in the control law (section 5.2, C3)
PAYLOAD_HELD_P0 = 1e-8


def _make_estimator(rig, use_estimator: bool, hold_payload: bool = False) -> Estimator:
    if not use_estimator:
        return _fixed_theta_source(rig)
    if hold_payload:
        return PayloadEstimator(rig, dataclasses.replace(load_estimator_config(), p0_mass=PAYLOAD_HELD_P0))
    return PayloadEstimator(rig)


class DiarcController:
    """C2 (``payload=True``) or C3 (``payload=False``) behind the Controller protocol.

    Parameters
    ----------
    rig : hydrolog.rig.Rig (the model rig: what the controller believes)
    config : DiarcConfig
    payload : bool, False holds theta_1 = m_t at 0 in the control law (C3)
    estimator : :class:`hydrolog.step.Estimator`, or None to build one
    """

    def __init__(self, rig, config: DiarcConfig, payload: bool = True, estimator=None):
        self.rig = rig
        self.config = config
        self.payload = payload
        self.name = "diarc" if payload else "diarc-noload"
        self.arm = rig.arm
        self.acts = rig.actuators
        g = config.gains
        self.k1, self.k2, self.k3 = (np.array(x) for x in (g.k1, g.k2, g.k3))
        self.gamma1, self.gamma2 = np.array(g.gamma1), np.array(g.gamma2)
        beta = rig.hydraulics.bulk_modulus
        self.theta2 = 1.0 / beta  # eq. 6: theta_2 = beta_e^-1, nominal
        self.theta2max = 1.0 / (config.beta_min_ratio * beta)
        self.k3_si = self.k3 * self.theta2max  # k3/theta2max with k3 = rate * theta2max^2
        mid = self.acts.stroke / 2
        Va, Vb = self.acts.chamber_volumes(mid)
        self.omega12 = np.asarray(config.omega_ratio) * hyd.a_o(Va, Vb, self.acts.area_a, self.acts.area_b)
        theta_nom = np.abs(self.arm.theta(0.0))
        theta_m = config.theta_max_scale * theta_nom
        theta_m[THETA.payload] = rig.payload_max
        self.theta_m_norm = float(np.linalg.norm(theta_m))  # ||theta_M|| of eq. 29
        # Omega_theta, the known parameter set the design assumes theta_hat stays in (eq. 29's theta_M):
        # the model rig's theta +- theta_max_scale |theta|, the payload in [0, payload_max]
        th_rig = self.arm.theta(0.0)
        self.theta_lo = th_rig - config.theta_max_scale * np.abs(th_rig)
        self.theta_hi = th_rig + config.theta_max_scale * np.abs(th_rig)
        self.theta_lo[THETA.payload], self.theta_hi[THETA.payload] = 0.0, rig.payload_max
        self.kq = np.array([j.valve.kq for j in rig.joints])
        self.u_max = np.array([j.valve.u_max for j in rig.joints])
        self.leak_max = (1.0 + config.theta_max_scale) * self.acts.leakage
        self.estimator = estimator if estimator is not None else _make_estimator(
            rig, config.use_estimator, hold_payload=not payload and config.c3_estimator == "paper")
        self.reset()

    # ------------------------------------------------------------ protocol
    def reset(self) -> None:
        c = self.config
        self.tracker = FadingMemoryFilter(N, c.velocity_bandwidth, self.rig.sample_time)
        self.refdiff = ReferenceDifferentiator(N, c.reference_window)
        self.d1_hat = np.zeros(N)
        self.d2_hat = np.zeros(N)
        # the law's constants (hydrolog.control.law.pack), taken afresh at every reset
        self._kc = self.arm.kernel.kw
        self._pj, self._sc = law.pack(self)
        self.u = np.zeros(N)
        # the valve-lag compensation (valve_lag.py), from the rig file's spool lags
        self.valve_lag = (ValveLagCompensator([j.valve.time_constant for j in self.rig.joints], c.valve_lead,
                                              self.u_max) if c.valve_lead > 1.0 else None)
        self.t_last = None
        self._diag: dict = {}
        self.estimator.reset()
        self._seed_sum = 0.0
        self._seed_n = 0

    def warm_up(self) -> None:
        """Load (or compile) the compiled law and estimator before a timed loop starts, on a
        copy of this controller (:func:`hydrolog.step.warm_up`)."""
        warm_up(self, self.rig, "step")

    def _start_seed(self, q, pa, pb) -> None:
        """Smooth start: until the estimator has learnt from its first block (its filters'
        warm-up, ~0.5 s), C2 takes the payload from the static torque balance of the samples
        seen so far (their mean, :func:`static_payload`) instead of the estimator's initial 0,
        so a payload already in the gripper does not make the arm sag at start-up."""
        if not self.payload or not self.config.start_seed or getattr(self.estimator, "n_updates", 1) > 0:
            return
        w = getattr(self.estimator, "w", None)
        w = np.ones(N) if w is None else w
        m_max = float(getattr(self.estimator, "m_max", self.rig.payload_max))
        self._seed_sum += static_payload(self.arm, self.acts, q, pa, pb, self.estimator.theta_hat, w, m_max)
        self._seed_n += 1

    def theta_control(self) -> np.ndarray:
        """The theta_hat the control law uses, shape (17,): C3 holds m_t at 0; C2 takes the
        start-up seed while the estimator has not learnt yet (see :meth:`_start_seed`)."""
        th = np.array(self.estimator.theta_hat, float)
        if self.config.project_theta:
            th = project_theta(th, self.theta_lo, self.theta_hi)  # onto Omega_theta (eq. 29's bound)
        if not self.payload:
            th[THETA.payload] = 0.0  # section 4: theta_1 = 0
        elif self._seed_n and getattr(self.estimator, "n_updates", 1) == 0:
            th[THETA.payload] = self._seed_sum / self._seed_n
        return th

    def _force(self, q, qd, qref, qd_d, qdd_d, theta):
        """F_Ld at one (state, reference) pair, shape (4,), with the current d1_hat, and the
        step's quantities there (:func:`hydrolog.control.law.force_law`, rows law.DIAG)."""
        out = np.zeros((len(law.DIAG), N))
        f = lambda x: np.ascontiguousarray(x, float)  # noqa: E731
        law.force_law(self._kc, self._pj, self._sc, f(q), f(qd), f(qref), f(qd_d), f(qdd_d), f(theta),
                      self.d1_hat, out)
        return out[law.D_FLD], out

    def step(self, sample: Sample) -> np.ndarray:
        """Valve voltages for this sample, shape (4,), V (held through non-finite samples).

        The law itself (eq. 10-29, the eq. 19 difference, eq. 25) is
        :func:`hydrolog.control.law.diarc_law`, compiled; here the estimator is fed, the
        measured angle tracked, the reference differentiated and theta_hat chosen.
        """
        t = float(sample.t)
        q, pa, pb, qref = (np.asarray(x, float) for x in (sample.q, sample.pa, sample.pb, sample.qref))
        self.estimator.update(sample)
        if not (np.isfinite(q).all() and np.isfinite(pa).all() and np.isfinite(pb).all()
                and np.isfinite(qref).all() and math.isfinite(t)):
            self._diag = {"held": 1.0}
            if self.valve_lag is not None:  # the valve holds the last command; its model follows
                self.valve_lag.hold(self.u, self.rig.sample_time)
            return self.u.copy()
        dt = self.rig.sample_time if self.t_last is None else t - self.t_last
        if not dt > 0:
            raise ControlError(f"time does not increase at t = {t} s")
        self.t_last = t
        self._start_seed(q, pa, pb)
        _, qd_hat, qdd_hat = self.tracker.update(q, dt)
        rd = self.refdiff.update(t, qref)  # qd_d, qdd_d, qddd_d
        theta = self.theta_control()
        ps = self.rig.hydraulics.supply_pressure
        if sample.ps is not None and math.isfinite(float(sample.ps)):
            ps = float(sample.ps)
        u = np.empty(N)
        d = np.empty((len(law.DIAG), N))
        law.diarc_law(self._kc, self._pj, self._sc, q, pa, pb, qref, qd_hat, qdd_hat, rd, theta,
                      float(ps), float(self.rig.hydraulics.tank_pressure), float(dt), self.d1_hat,
                      self.d2_hat, u, d)
        u_law = u
        if self.valve_lag is not None:
            u = self.valve_lag.update(u_law, dt)
        self.u = u
        self._diag = {"Z1": d[law.D_Z1], "Z2": d[law.D_Z2], "Z3": d[law.D_Z3], "F_Ld": d[law.D_FLD],
                      "F_L": d[law.D_FL], "Q_Ld": d[law.D_QLD], "dF_Ldc": d[law.D_DF],
                      "d1_hat": self.d1_hat.copy(), "d2_hat": self.d2_hat.copy(), "qd_hat": qd_hat,
                      "qd_d": rd[0], "k2s1": d[law.D_K2S1], "k2s2": d[law.D_K2S2], "F_Lda1": d[law.D_FLDA1],
                      "m_hat": float(theta[THETA.payload]) if self.payload else 0.0, "u_law": u_law}
        return u.copy()

    def diagnostics(self) -> dict:
        return dict(self._diag)


def _build(rig, payload: bool, options: dict) -> DiarcController:
    opts = dict(options)
    config = opts.pop("config", None)
    if config is None or isinstance(config, (str, Path)):
        config = load_diarc_config(config)
    gain_set = opts.pop("gains", None)
    estimator = opts.pop("estimator", None)
    model_rig = opts.pop("model_rig", None)
    if model_rig is not None:
        # a calibrated rig file (hydrolog calibrate) for the model and the estimator: the
        # loop keeps the sample time of the rig it runs on
        mr = model_rig if isinstance(model_rig, Rig) else load_rig(model_rig)
        rig = mr.replace(sample_time=rig.sample_time)
    config = config.for_rig(rig, gain_set)  # the file's set on its own rig, else derived (docs/tuning.md)
    gain_over = {k: tuple(float(x) for x in np.broadcast_to(np.asarray(opts.pop(k), float), (N,)))
                 for k in _VEC if k in opts}
    if gain_over:
        config = dataclasses.replace(config, gains=dataclasses.replace(config.gains, **gain_over))
    fields = {f.name for f in dataclasses.fields(DiarcConfig)}
    bad = sorted(set(opts) - fields)
    if bad:
        raise ControlError(f"unknown DIARC option(s) {', '.join(bad)}; "
                           f"known: config, gains, estimator, model_rig, {', '.join(_VEC + tuple(sorted(fields)))}")
    for k in _COMMON_VEC:
        if k in opts:
            opts[k] = tuple(float(x) for x in np.broadcast_to(np.asarray(opts[k], float), (N,)))
    if opts:
        config = dataclasses.replace(config, **opts)
    if rig.n != N:
        raise ControlError(f"DIARC is written for {N} joints, the rig has {rig.n}")
    return DiarcController(rig, config, payload=payload, estimator=estimator)


def make_diarc(rig, **options) -> DiarcController:
    """C2: DIARC with payload compensation.

    Options: ``config`` (DiarcConfig or TOML path), ``gains`` (gain set name; ``derived``: from the
    rig file; by default the file's own set on the rig it names, derived on any other), ``estimator``
    (an object with the PayloadEstimator attributes), ``model_rig`` (a rig file, e.g. the
    calibrated one from ``hydrolog calibrate``, for the model and the estimator), the gains
    ``k1 .. gamma2`` and any DiarcConfig field.
    """
    return _build(rig, True, options)


def make_diarc_noload(rig, **options) -> DiarcController:
    """C3: DIARC with theta_1 = m_t held at 0 (section 4)."""
    return _build(rig, False, options)
