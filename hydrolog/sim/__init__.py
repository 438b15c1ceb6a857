"""The closed-loop simulator: a physical rig, its sensors, a controller at the sample time.

``simulate(scenario, ...) -> Log``: the controller runs at the rig's sample time (25 ms) on
what the sensors read and its command is held (zero-order hold) over the plant's fine
substeps (:mod:`hydrolog.sim.plant`).  The log records, per sample, exactly the Sample the
controller saw (t, q, pa, pb, ps, qref), the command it sent (u) and the true payload
(m_true); ``meta.extra`` holds the seeds, the scenario, the controller and the plant's
diagnostics (time in saturation, end-stop contact, supply sag and pump demand).

A scenario's ``dropout_rate`` blanks whole samples (NaN q, pa, pb, ps: the controller holds its
command); its ``time_jitter`` moves the recorded time stamps (1 sigma, clipped to 40 % of a
period) while the plant is still sampled every period.  Neither applies with ``ideal``.
"""

from __future__ import annotations

import numpy as np

from hydrolog.control.base import make_controller
from hydrolog.errors import ConfigError
from hydrolog.io.log import Log, LogMeta
from hydrolog.recipes import label
from hydrolog.rig import Rig, load_rig
from hydrolog.sim.budget import check_fits
from hydrolog.sim.perturb import LAB_RIG_SEED, PhysicalRig, nominal_rig, perturb_rig
from hydrolog.sim.plant import DEFAULT_DT, Plant
from hydrolog.sim.sensors import noise_width
from hydrolog.sim.scenario import Scenario, load_scenario, parse_schedule, validate_scenario
from hydrolog.sim.trajectory import LoadSchedule
from hydrolog.step import Sample
from hydrolog.trace import TraceRecorder

__all__ = ["simulate", "load_scenario", "Scenario", "Plant", "LAB_RIG_SEED", "perturb_rig",
           "nominal_rig", "PhysicalRig", "resolve_schedule", "saturation_stats"]


def resolve_schedule(scenario: Scenario, load_mass=None, load_schedule=None) -> LoadSchedule:
    """The payload schedule: ``load_schedule`` (string "T:KG,..." or pairs) over ``load_mass``
    (a constant) over the scenario's own."""
    if load_schedule is not None:
        if isinstance(load_schedule, LoadSchedule):
            return load_schedule
        return parse_schedule(load_schedule)
    if load_mass is not None:
        if not np.isfinite(load_mass) or load_mass < 0:
            raise ConfigError(f"--load-mass must be a finite mass >= 0 kg, got {load_mass}")
        return LoadSchedule.constant(load_mass)
    return scenario.load


def saturation_stats(u, u_max, dt: float) -> dict:
    """Time in saturation per joint: fraction of samples at +-u_max and the longest run (s).

    u : ndarray, shape (N, n), V;  u_max : shape (n,), V;  dt : s (sample period)
    """
    sat = np.abs(u) >= np.asarray(u_max) * (1 - 1e-9)
    longest = np.zeros(sat.shape[1])
    for i in range(sat.shape[1]):
        run = best = 0
        for s in sat[:, i]:
            run = run + 1 if s else 0
            best = max(best, run)
        longest[i] = best * dt
    return {"saturation_fraction": sat.mean(0).tolist(), "longest_saturation_s": longest.tolist()}


#: samples whose sensor noise is drawn at once (rows of one ``standard_normal`` call)
_NOISE_CHUNK = 4096

#: s since the Unix epoch: every simulated log starts at 2000-01-01 00:00:00 UTC, a fixed, visibly
#: synthetic date, so its MCAP and bag stamps (start_time + t) are reproducible and not 1970
#: (docs/design.md, "Traces")
SIM_EPOCH = 946_684_800.0


def simulate(scenario, rig=None, controller="pid", load_mass=None, load_schedule=None, duration=None,
             rig_seed=None, seed=0, ideal=False, controller_options=None, dt: float = DEFAULT_DT) -> Log:
    """Run a closed-loop simulation and return its log.

    Parameters
    ----------
    scenario : Scenario, or a path / name in recipes/scenarios
    rig : Rig, path, name or None (lab4dof): the nominal rig the controller is built for
    controller : str: pid, diarc or diarc-noload (hydrolog.control.make_controller)
    load_mass : float, kg: a constant payload (overrides the scenario's schedule)
    load_schedule : "T:KG,T:KG", [(t, kg), ...] or LoadSchedule (overrides load_mass)
    duration : s (default: the scenario's)
    rig_seed : int or None: the physical rig (None: LAB_RIG_SEED, "the lab's rig")
    seed : int: sensor noise, dropouts and jitter
    ideal : bool: the nominal rig, no noise, quantization, Stribeck friction or deadband
    controller_options : dict passed to the controller's factory
    dt : s: plant integration step (<= 1 ms)

    Returns
    -------
    Log with t, q1..4, pa1..4, pb1..4, ps, u1..4, qref1..4, m_true (SI)
    """
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if not isinstance(rig, Rig):
        rig = load_rig(rig or "lab4dof")
    if not 0 < dt <= 1e-3 + 1e-15:
        raise ConfigError(f"plant step dt must be in (0, 1 ms], got {dt}")
    validate_scenario(sc, rig)
    schedule = resolve_schedule(sc, load_mass, load_schedule)
    T = sc.duration if duration is None else float(duration)
    check_fits(T, rig.sample_time)  # finite, positive, and its log fits in memory (sim/budget.py)
    if ideal:
        physical = nominal_rig(rig)
    else:
        physical = perturb_rig(rig, LAB_RIG_SEED if rig_seed is None else int(rig_seed))
    ctrl = make_controller(controller, rig, **(controller_options or {}))
    ctrl.reset()

    Ts = rig.sample_time
    N = int(round(T / Ts)) + 1
    t_nom = np.arange(N) * Ts
    qref, _, _ = sc.trajectory.evaluate(t_nom)
    m_true = schedule.mass_at(t_nom).astype(float)
    plant = Plant(physical, m_true[0], payload_radius=sc.payload_radius, ideal=ideal, q0=qref[0], dt=dt)
    n = rig.n
    # sensor noise from `seed`; dropouts and jitter from their own stream, so turning them on
    # leaves the noise of the other samples as it was
    rng = None if ideal else np.random.default_rng([int(seed), 1])
    rng_events = np.random.default_rng([int(seed), 2])
    drop = np.zeros(N, bool)
    t_log = t_nom.copy()
    if not ideal:
        if sc.dropout_rate > 0:
            drop = rng_events.uniform(size=N) < sc.dropout_rate
            drop[0] = False
        if sc.time_jitter > 0:
            jit = np.clip(rng_events.normal(0.0, sc.time_jitter, N), -0.4 * Ts, 0.4 * Ts)
            jit[0] = 0.0
            t_log = t_nom + jit

    # the log's columns (hydrolog.trace): exactly the Sample the controller saw, its command
    # and the true payload
    rec = TraceRecorder(("t", "q", "pa", "pb", "ps", "u", "qref", "m_true"), n, capacity=N)
    width = noise_width(n)
    for k in range(N):
        if rng is not None and k % _NOISE_CHUNK == 0:  # the same numbers as one draw per sample
            z = rng.standard_normal((min(_NOISE_CHUNK, N - k), width))
        plant.set_load(m_true[k])
        meas = plant.measure(z=None if rng is None else z[k % _NOISE_CHUNK])
        if drop[k]:
            q = pa = pb = np.full(n, np.nan)
            ps = np.nan
        else:
            q, pa, pb, ps = meas.q, meas.pa, meas.pb, meas.ps
        sample = Sample(t=float(t_log[k]), q=q, pa=pa, pb=pb, qref=qref[k].copy(), ps=ps)
        u = np.asarray(ctrl.step(sample), float)
        row = rec.row(k)
        rec.put_sample(row, sample)
        rec.put(row, "u", u)
        if k < N - 1:
            plant.step(u, Ts)

    rec.block("m_true")[:] = m_true
    frame = rec.frame()
    U = rec.block("u")

    d = plant.diag
    standing = plant.params.p_crack + plant.params.pump_flow / plant.params.relief_gain  # no draw
    u_max = plant.params.u_max
    diagnostics = {
        **saturation_stats(U, u_max, Ts),
        "end_stop_time_s": d.end_stop_time.tolist(),
        "max_end_stop_penetration_m": d.max_penetration.tolist(),
        "min_stop_margin_m": d.min_stop_margin.tolist(),
        "pump_demand_ratio": d.max_draw / plant.params.pump_flow,
        "over_demand_time_s": d.over_demand_time,
        "min_supply_pressure_pa": d.min_ps,
        "max_supply_pressure_pa": d.max_ps,
        "standing_supply_pressure_pa": standing,
        "supply_sag_pa": standing - d.min_ps,
        "pump_limited_time_s": d.pump_limited_time,
        "dropouts": int(drop.sum()),
    }
    meta = LogMeta(
        start_time=SIM_EPOCH, source=f"simulate:{sc.name}", format="sim", rig=rig.name, sample_period=Ts,
        extra={
            "kind": "simulation", "scenario": sc.name, "scenario_source": _short_path(sc.source),
            "controller": controller, "controller_options": {k: _jsonable(v) for k, v in
                                                             (controller_options or {}).items()},
            "seed": int(seed), "rig_seed": None if ideal else physical.seed, "ideal": bool(ideal),
            "load_schedule": schedule.pairs(), "payload_radius": sc.payload_radius,
            "duration": T, "plant_dt": dt, "plant": diagnostics,
        },
    )
    return Log(frame, meta).validate()


def _short_path(path: str) -> str:
    """A packaged recipe as ``recipes/<kind>/<file>`` (so logs do not carry the machine's layout)."""
    return label(path)


def _jsonable(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (tuple, list)):
        return [_jsonable(x) for x in v]
    if isinstance(v, (str, int, float, bool)) or v is None:
        return v
    return str(v)
