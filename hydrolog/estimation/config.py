"""Estimator settings: one frozen dataclass, read from ``recipes/estimators/*.toml`` here only.

CLI flags override fields with :func:`dataclasses.replace`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from hydrolog import recipes
from hydrolog.errors import ConfigError

#: what can be estimated (the rest of the 17 columns of eq. 6 is taken from the rig file)
ESTIMATE_SETS = {
    "payload": ("m_t",),
    "payload+friction": ("m_t", "Fc", "Fv"),
    "payload+friction+offsets": ("m_t", "Fc", "Fv", "off"),
    "all": ("m_t", "m", "Fc", "Fv", "off"),
}


@dataclass(frozen=True)
class EstimatorConfig:
    """Settings of :class:`hydrolog.estimation.PayloadEstimator` (SI units).

    estimate : one of ESTIMATE_SETS: which groups of eq. 6's parameters RLS estimates
    sigma : s, time constant of the regressor / torque filter of eq. 31
    sigma_v : s, time constant of the derivative filter that gives joint velocities
    coulomb_eps : rad/s, width of the smooth sign tanh(qd / eps) of the Coulomb column
    coulomb_hold : rad/s, below this speed the Coulomb column keeps its last value (0 = off)
    v_min : rad/s, a joint's row weighs ``rest_weight`` while its filtered speed is below
        (the stiction band; 0 = every row weighs 1); also used by ``hydrolog calibrate``
    rest_weight : weight (0..1) of those rows
    forgetting_time : s, 1/alpha of eq. 34 (memory of RLS); 0 or inf = no forgetting
    rls_block : samples per RLS measurement update (1 = every sample; 8 = every 0.2 s at 40 Hz,
        exactly the 8 sequential updates without forgetting between them, ~6x faster)
    p0_mass : kg^2, initial payload gain Gamma_bar_1 (eq. 38 resets to it)
    p0_link : kg^2; p0_coulomb, p0_viscous, p0_offset : (N m)^2, (N m s/rad)^2, (N m)^2
    bound_factor : covariance bound of eq. 34 as a multiple of the initial diag(P)
    torque_scale : N m per joint, the row weights nu of eq. 34 (residual scale per joint)
    payload_max : kg, upper projection bound of eq. 36 (None = the rig's payload_max)
    warmup : s after the start and after every gap before RLS learns (filters settle)
    gap_factor : a step longer than gap_factor * sample period is a gap (dropped samples)
    detect : enable eq. 37-38 load-change detection and gain reset
    detect_threshold_kg, detect_threshold_rel : |payload residual| that triggers, kg and x m_hat
    detect_tau : s, smoothing of the payload residual; detect_hold : s it must persist
    detect_refractory : s after start or an event before the next detection
    ci_block : s, batch length of the batch-means autocorrelation correction of the interval
    ci_floor_kg, ci_floor_rel : systematic part added in quadrature to the 95 % half-width
    vectorised : estimate_log computes filters and regressors for the whole log at once
    """

    estimate: str = "payload+friction"
    sigma: float = 0.08
    sigma_v: float = 0.03
    coulomb_eps: float = 0.03
    coulomb_hold: float = 0.0
    v_min: float = 0.03
    rest_weight: float = 0.3
    forgetting_time: float = 60.0
    rls_block: int = 8
    p0_mass: float = 100.0
    p0_link: float = 4.0
    p0_coulomb: float = 400.0
    p0_viscous: float = 400.0
    p0_offset: float = 400.0
    bound_factor: float = 1.0
    torque_scale: tuple[float, ...] = (20.0, 5.0, 5.0, 5.0)
    payload_max: float | None = None
    warmup: float = 0.3
    gap_factor: float = 1.5
    detect: bool = True
    detect_threshold_kg: float = 1.2
    detect_threshold_rel: float = 0.2
    detect_tau: float = 0.3
    detect_hold: float = 0.4
    detect_refractory: float = 1.5
    ci_block: float = 2.0
    ci_floor_kg: float = 0.02
    ci_floor_rel: float = 0.005
    vectorised: bool = True
    name: str = "default"

    def validate(self, where: str = "estimator config") -> "EstimatorConfig":
        if self.estimate not in ESTIMATE_SETS:
            raise ConfigError(f"{where}: 'estimate' must be one of {', '.join(ESTIMATE_SETS)}, "
                              f"got {self.estimate!r}")
        for k in ("sigma", "sigma_v", "coulomb_eps", "p0_mass", "p0_link", "p0_coulomb",
                  "p0_viscous", "p0_offset", "bound_factor", "gap_factor", "detect_tau",
                  "ci_block"):
            v = getattr(self, k)
            if not (isinstance(v, (int, float)) and v > 0):
                raise ConfigError(f"{where}: '{k}' must be a positive number, got {v!r}")
        for k in ("forgetting_time", "coulomb_hold", "v_min", "rest_weight", "warmup", "detect_threshold_kg", "detect_threshold_rel",
                  "detect_hold", "detect_refractory", "ci_floor_kg", "ci_floor_rel"):
            v = getattr(self, k)
            if not (isinstance(v, (int, float)) and v >= 0):
                raise ConfigError(f"{where}: '{k}' must be a number >= 0, got {v!r}")
        if isinstance(self.rls_block, bool) or not isinstance(self.rls_block, int) or self.rls_block < 1:
            raise ConfigError(f"{where}: 'rls_block' must be an integer >= 1, got {self.rls_block!r}")
        if len(self.torque_scale) != 4 or any(not s > 0 for s in self.torque_scale):
            raise ConfigError(f"{where}: 'torque_scale' must list 4 positive numbers")
        if self.payload_max is not None and not self.payload_max > 0:
            raise ConfigError(f"{where}: 'payload_max' must be positive")
        return self


def load_estimator_config(path_or_name=None) -> EstimatorConfig:
    """Read estimator settings from a TOML file or a name in ``recipes/estimators``.

    ``None`` gives ``recipes/estimators/default.toml`` (or the built-in defaults if absent).
    Unknown keys and bad values raise :class:`ConfigError` naming the key and the file.
    """
    if path_or_name is None:
        path_or_name = "default"
        if not recipes.resolve(path_or_name, "estimators").is_file():
            return EstimatorConfig().validate()
    data, p = recipes.read_toml(path_or_name, "estimators", "estimator settings file")
    return config_from_dict(data, str(p))


def config_from_dict(data: dict, where: str = "estimator config") -> EstimatorConfig:
    known = {f.name: f for f in dataclasses.fields(EstimatorConfig)}
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ConfigError(f"{where}: unknown key '{unknown[0]}'")
    kw = dict(data)
    if "torque_scale" in kw:
        ts = kw["torque_scale"]
        if not isinstance(ts, list) or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in ts):
            raise ConfigError(f"{where}: 'torque_scale' must be an array of numbers")
        kw["torque_scale"] = tuple(float(v) for v in ts)
    for k, v in kw.items():
        f = known[k]
        if f.type in ("float", "float | None") and v is not None:
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ConfigError(f"{where}: '{k}' must be a number, got {v!r}")
            kw[k] = float(v)
        if f.type == "bool" and not isinstance(v, bool):
            raise ConfigError(f"{where}: '{k}' must be true or false, got {v!r}")
        if f.type == "str" and not isinstance(v, str):
            raise ConfigError(f"{where}: '{k}' must be a string, got {v!r}")
    return EstimatorConfig(**kw).validate(where)
