"""Controller studies on the simulated rig: section 4 (Table 2's form) and Set 2's tracking.

kinds
-----
controllers : section 4: one scenario (paper_sim: 10 kg sphere, P2P) with C1 (pid), C2
    (diarc) and C3 (diarc-noload) on the default non-ideal plant at the rig's 25 ms sample
    time; per controller and joint the max error, RMSE (deg) and IAE (deg s), in Table 2's
    form, and the reduction of C2's max error against C3 and C1 in %.  Figures are taken
    from ``eval_from_s`` on (the same window for every controller; the whole-run figures are
    reported beside them).  Optionally the paper's Table 1 gains at several sample times
    (``table1_sample_times``), to show at which rate they run.
handling_tracking : Set 2 with C2: per payload the joint and load-point tracking (max and the
    95th percentile of |e|) and the closed-loop estimate of C2's own estimator at
    ``probe_time``.

Output, through the report code (:mod:`hydrolog.studies.output`): ``<kind>.md``,
``<kind>.html`` (self-contained), ``<kind>.json`` and the figures' PNGs (tracking error per
joint of one run per controller or payload) in the output folder.  Runs go to parallel
processes (``jobs``).
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from hydrolog.control.diarc import DEFAULT_CONFIG, load_diarc_config
from hydrolog.control.tuning import derive_diarc, tuned_config_toml
from hydrolog.errors import ConfigError
from hydrolog.estimation import estimate_log, load_estimator_config
from hydrolog.estimation.calibrate import calibrate
from hydrolog.io.atomic import write_text_atomic
from hydrolog.metrics.tracking import tracking_figures
from hydrolog.model.hydraulics import a_o
from hydrolog.recipes import read_toml
from hydrolog.report.render import Section
from hydrolog.rig import load_rig, rig_to_toml
from hydrolog.sim import load_scenario, simulate
from hydrolog.sim.verify import VERIFY_DURATION, choose, run_verify_job, verify_jobs
from hydrolog.studies.output import (figure_joint_errors_compare, fmt, recipe_value, series, table as _table,
                                     write_study)
from hydrolog.studies.runs import run_all

LABELS = {"pid": "C1", "diarc": "C2", "diarc-noload": "C3"}


# ---------------------------------------------------------------- small helpers


#: recipe values: a float may be 0 here (eval_from_s = 0)
_get = functools.partial(recipe_value, zero_ok=True)
_f = functools.partial(fmt, missing="n/a")


def _known(recipe, keys):
    bad = sorted(k for k in recipe if not k.startswith("_") and k not in keys)
    if bad:
        raise ConfigError(f"{recipe.get('_source', 'study recipe')}: unknown key '{bad[0]}'")


# ---------------------------------------------------------------- calibration, one run


def calibrate_rig(recipe: dict, out: Path) -> dict | None:
    """As a user does on a real machine: an empty-arm P2P run with C1, ``hydrolog calibrate``
    (hydrolog.estimation.calibrate.calibrate) and ``calibrated_rig.toml`` in ``out``; the DIARC
    runs then take it as their model (``model_rig``).  None when ``calibrate = false``."""
    flag = recipe.get("calibrate", True)
    if not isinstance(flag, bool):
        raise ConfigError(f"{recipe.get('_source', 'study recipe')}: 'calibrate' must be true or false")
    if not flag:
        return None
    rig = load_rig(_get(recipe, "rig", "lab4dof", str))
    scen = _get(recipe, "calibration_scenario", "paper_p2p", str)
    seed = _get(recipe, "calibration_seed", 100, int)
    rig_seed = _get(recipe, "rig_seed", None, int)
    log = simulate(scen, rig=rig, controller="pid", load_mass=0.0, rig_seed=rig_seed, seed=seed,
                   duration=_get(recipe, "calibration_duration", None, float))
    rig_out, rep = calibrate(log, rig, load_estimator_config())
    path = out / "calibrated_rig.toml"
    header = (f"Calibrated by the controllers study from a simulated empty-arm run: scenario {scen}, "
              f"rig seed {rig_seed if rig_seed is not None else 'lab default'}, noise seed {seed}, C1.")
    write_text_atomic(path, rig_to_toml(rig_out, header))
    return {"path": str(path), "scenario": scen, "seed": seed}


def run_job(job: dict) -> dict:
    """Simulate one closed-loop run and take its tracking (and, for DIARC, estimate) figures."""
    rig = load_rig(job["rig"])
    if job.get("sample_time"):
        rig = rig.replace(sample_time=float(job["sample_time"]))
    log = simulate(job["scenario"], rig=rig, controller=job["controller"], load_schedule=job.get("schedule"),
                   duration=job.get("duration"), rig_seed=job.get("rig_seed"), seed=job["seed"],
                   controller_options=job.get("options") or None)
    t, q, qref = log.t, log.block("q"), log.block("qref")
    geom = rig.arm.geom
    out = {k: job[k] for k in ("controller", "seed") if k in job}
    out.update({k: job.get(k) for k in ("mass", "sample_time", "label", "rig_key", "rig_seed")})
    whole = tracking_figures(t, q, qref, geom)
    m = t >= job.get("eval_from", 0.0)
    win = tracking_figures(t[m], q[m], qref[m], geom)
    for name, tr in (("whole", whole), ("window", win)):
        tab = tr.per_joint()
        out[name] = {"max_error_deg": tab.max_error_deg.tolist(), "rmse_deg": tab.rmse_deg.tolist(),
                     "iae_deg_s": tab.iae_deg_s.tolist(), "p95_deg": tab.p95_deg.tolist(),
                     "cartesian": tr.cartesian(),
                     "cart_max_axis_cm": [tr.stats[f"cart_max_error_cm_{a}"] for a in "xyz"],
                     "cart_p95_axis_cm": [tr.stats[f"cart_p95_cm_{a}"] for a in "xyz"]}
    if job.get("keep_series"):
        out["series"] = series(t, q=q, qref=qref)  # for the study's figure; not in the JSON
    out["plant"] = {k: log.meta.extra["plant"][k] for k in ("saturation_fraction", "end_stop_time_s",
                                                             "pump_demand_ratio")}
    u = log.block("u")
    out["u_sat_fraction"] = float(np.mean(np.abs(u) >= 0.999 * rig.joints[0].valve.u_max))
    # unusable: the loop rings (> 1 deg) or the valves sit at their limits (> 20 % of the time)
    out["diverged"] = bool(not np.all(np.isfinite(q[np.isfinite(q).any(1)]))
                           or max(out["whole"]["max_error_deg"]) > 1.0 or out["u_sat_fraction"] > 0.2)
    if job.get("payload_torque"):
        # the payload's own gravity torque per joint over the run's poses (G is affine in m_t, eq. 3),
        # N m: set beside the robust bound d1_max that C3's d1_hat may reach (eq. 25)
        qv = q[np.isfinite(q).all(1)]
        g = rig.arm.gravity(qv, float(job["mass"])) - rig.arm.gravity(qv, 0.0)
        out["payload_torque_nm"] = np.abs(g).max(0).tolist() if len(qv) else [float("nan")] * q.shape[1]
    if job["controller"].startswith("diarc") and job.get("estimate", True):
        # the closed-loop estimate: replaying the log through the same estimator gives exactly
        # what DIARC's indirect part had (tests/test_replay.py)
        mr = (job.get("options") or {}).get("model_rig")
        est_rig = load_rig(mr).replace(sample_time=rig.sample_time) if mr else rig  # C2's own model
        est = estimate_log(log, est_rig)
        out["estimate"] = {"final_kg": float(est.m_hat[-1]), "probes": {}}
        for tp in job.get("probe_times", []):
            k = int(np.searchsorted(t, tp))
            if k < len(t):
                out["estimate"]["probes"][str(tp)] = {
                    "m_hat": float(est.m_hat[k]),
                    "max_abs_err_after": float(np.nanmax(np.abs(est.m_hat[k:] - log.frame["m_true"].to_numpy()[k:])))}
    return out


# ---------------------------------------------------------------- section 4, Table 2


def hydraulic_frequencies(rig, q, load_mass: float = 0.0):
    """Undamped hydraulic natural frequency of each joint, rad/s, shape (4,).

    omega_h = sqrt(beta A_O mu^2 / M_ii): the oil columns' stiffness (eq. 4: beta A_O mu^2,
    N m/rad) against the joint's own inertia (diagonal of M(q) with the payload).
    """
    acts = rig.actuators
    q = np.asarray(q, float)
    Va, Vb = acts.chamber_volumes(acts.piston_position(q))
    k = rig.hydraulics.bulk_modulus * a_o(Va, Vb, acts.area_a, acts.area_b) * acts.mu(q) ** 2
    return np.sqrt(k / np.diag(rig.arm.mass_matrix(q, load_mass)))


def _reduction(a, b):
    """Reduction of a against b in %: 100 (b - a) / b."""
    return 100.0 * (b - a) / b if b > 0 else float("nan")


def controllers_acceptance(table: dict) -> dict:
    """The controllers study's acceptance (docs/design.md, "Studies"): per joint C2 max < C3 max
    < C1 max; C2 cuts C3's max by >= 25 % on joints 2-4."""
    c1, c2, c3 = (np.array(table[k]["max_error_deg"]) for k in ("C1", "C2", "C3"))
    red3 = [_reduction(a, b) for a, b in zip(c2, c3)]
    red1 = [_reduction(a, b) for a, b in zip(c2, c1)]
    order = [bool(a < b < c) for a, b, c in zip(c2, c3, c1)]
    return {"order_c2_lt_c3_lt_c1": order, "all_ordered": all(order),
            "reduction_vs_c3_pct": red3, "reduction_vs_c1_pct": red1,
            "reduction_vs_c3_ge_25pct_joints_2_4": all(r >= 25.0 for r in red3[1:])}


def _aggregate(runs):
    """Over seeds: the worst max error, the mean RMSE and IAE, per joint."""
    w = [r["window"] for r in runs]
    return {"max_error_deg": np.max([x["max_error_deg"] for x in w], 0).tolist(),
            "rmse_deg": np.mean([x["rmse_deg"] for x in w], 0).tolist(),
            "iae_deg_s": np.mean([x["iae_deg_s"] for x in w], 0).tolist(),
            "whole_max_error_deg": np.max([r["whole"]["max_error_deg"] for r in runs], 0).tolist(),
            "cart_max_error_cm": max(x["cartesian"]["max_error_cm"] for x in w)}


def run_controllers(recipe: dict, out: Path, jobs: int = 2, on_run=None) -> dict:
    """Section 4 on the simulated rig: Table 2's form for C1, C2, C3; controllers.md/.json."""
    _known(recipe, {"kind", "description", "scenario", "rig", "rig_seed", "seeds", "duration", "load_mass",
                    "eval_from_s", "controllers", "table1_sample_times", "table1_duration", "calibrate",
                    "calibration_seed", "calibration_scenario", "calibration_duration"})
    scenario = _get(recipe, "scenario", "paper_sim", str)
    rig = _get(recipe, "rig", "lab4dof", str)
    seeds = _get(recipe, "seeds", [0], "int_list")
    duration = _get(recipe, "duration", None, float)
    load_mass = _get(recipe, "load_mass", None, float)
    eval_from = _get(recipe, "eval_from_s", 0.0, float)
    ctrls = _get(recipe, "controllers", ["pid", "diarc", "diarc-noload"], "str_list")
    if set(ctrls) != set(LABELS):
        raise ConfigError(f"{recipe.get('_source')}: 'controllers' must be pid, diarc and diarc-noload")
    t1_rates = _get(recipe, "table1_sample_times", [], "num_list") if recipe.get("table1_sample_times") else []
    t1_dur = _get(recipe, "table1_duration", 10.0, float)
    sched = None if load_mass is None else f"0:{load_mass}"
    base = {"scenario": scenario, "rig": rig, "rig_seed": _get(recipe, "rig_seed", None, int),
            "duration": duration, "schedule": sched, "eval_from": eval_from}
    cal = calibrate_rig(recipe, out)
    model = {"model_rig": cal["path"]} if cal else {}
    jl = [dict(base, controller=c, seed=s, options=model if c != "pid" else None, keep_series=s == seeds[0])
          for c in ctrls for s in seeds]
    jl += [dict(base, controller="diarc", seed=seeds[0], duration=t1_dur, sample_time=ts,
                options={"gains": "table1", **model}, label="table1", estimate=False) for ts in t1_rates]
    results = run_all(run_job, jl, jobs, on_run)
    kept = {LABELS[r["controller"]]: r.pop("series") for r in results if "series" in r}
    main = [r for r in results if r.get("label") != "table1"]
    table = {LABELS[c]: _aggregate([r for r in main if r["controller"] == c]) for c in ctrls}
    acc = controllers_acceptance(table)

    title = f"Section 4 on the simulated rig: {scenario}, C1 / C2 / C3"
    intro = (f"Non-ideal plant (the lab's rig, noise seeds {seeds}), sample time from the rig file; C2 and C3 "
             + ("use the rig file calibrated on an empty-arm run (calibrated_rig.toml), " if cal else
                "use the nominal rig file, ")
             + f"figures over t >= {eval_from:g} s (max over seeds, RMSE and IAE averaged). "
             "Table 2's form; RMSE in deg here (the paper's column says 1e-6 deg).")
    rows = []
    for lab in ("C1", "C2", "C3"):
        d = table[lab]
        for j in range(4):
            rows.append([lab if j == 0 else "", f"Joint-{j + 1}", _f(d["max_error_deg"][j]), _f(d["rmse_deg"][j], ".4f"),
                         _f(d["iae_deg_s"][j]), _f(d["whole_max_error_deg"][j])])
    tables = [_table("Tracking per joint (Table 2's form)",
                     ["Controller", "Angle", "Max error (deg)", "RMSE (deg)", "IAE (deg s)",
                      "Max error, whole run (deg)"], rows),
              _table("Reduction of C2's max error (%)", ["", "Joint-1", "Joint-2", "Joint-3", "Joint-4"],
                     [["vs C3"] + [_f(x, ".1f") for x in acc["reduction_vs_c3_pct"]],
                      ["vs C1"] + [_f(x, ".1f") for x in acc["reduction_vs_c1_pct"]]])]
    notes = ["Load point max error: " + ", ".join(f"{k} {_f(table[k]['cart_max_error_cm'])} cm" for k in table),
             "Acceptance: C2 < C3 < C1 per joint: "
             + ", ".join(f"j{j + 1} {'yes' if o else 'NO'}" for j, o in enumerate(acc["order_c2_lt_c3_lt_c1"]))
             + f"; C2 cuts C3's max by >= 25 % on joints 2-4: {'yes' if acc['reduction_vs_c3_ge_25pct_joints_2_4'] else 'NO'}"]
    est = [r.get("estimate") for r in main if r["controller"] == "diarc"]
    if est and est[0]:
        notes.append("C2's closed-loop payload estimate at the end: "
                     + ", ".join(f"{_f(e['final_kg'])} kg" for e in est))
    figures = {"tracking_errors": figure_joint_errors_compare(
        kept, f"Joint tracking error of C1 / C2 / C3 on {scenario}, noise seed {seeds[0]}")}
    captions = {"tracking_errors": f"Tracking error e = q - q_ref per joint, deg, of each controller on "
                                   f"{scenario} (noise seed {seeds[0]}, the whole run)"}
    sections = [Section("Tracking per joint", text=intro, tables=tables),
                Section("Acceptance", text="\n\n".join(notes), figures=["tracking_errors"])]
    t1 = [r for r in results if r.get("label") == "table1"]
    if t1:
        rg = load_rig(base["rig"])
        sc = load_scenario(scenario)
        q0 = sc.trajectory.evaluate(np.array([0.0]))[0][0]
        wh = hydraulic_frequencies(rg, q0, load_mass if load_mass is not None else sc.load.mass_at(np.array([0.0]))[0])
        k1 = np.array(dict(load_diarc_config().sets)["table1"].k1)
        sections.append(Section(
            "Table 1 gains (the paper's) at several sample times",
            text=f"Table 1's k1 = {k1.tolist()} 1/s asks the position loop for more than the rig gives: "
                 f"k1 dt = {[round(float(x), 2) for x in k1 * rg.sample_time]} at {1000 * rg.sample_time:g} ms "
                 "(a sampled loop around a flow-controlled actuator needs k1 dt well below 1), and k1 is of "
                 f"the order of the joints' hydraulic natural frequencies {[round(float(x)) for x in wh]} rad/s "
                 f"(k1 / omega_h = {[round(float(x), 2) for x in k1 / wh]}, start pose with the payload; a "
                 "position bandwidth must stay well below omega_h), so a faster sample time alone does not "
                 "cure it.  The retuned k1 (10-16 1/s) is what runs here.",
            tables=[_table("Table 1 gains per sample time",
                           ["Sample time (ms)", "Max error j1..j4 (deg)", "Time at +-u_max (%)",
                            "Unusable (> 1 deg or > 20 % at +-u_max)"],
                           [[_f(1000 * r["sample_time"], ".1f"), ", ".join(_f(x) for x in r["whole"]["max_error_deg"]),
                             _f(100 * r["u_sat_fraction"], ".1f"), "yes" if r["diverged"] else "no"] for r in t1])]))
    data = {"kind": "controllers", "recipe": recipe.get("_source"), "scenario": scenario, "seeds": seeds,
            "calibration": cal,
            "eval_from_s": eval_from, "table2": table, "acceptance": acc, "runs": results,
            "rigs": {"nominal": {"acceptance": acc}}}
    write_study(out, "controllers", title, sections, data, figures, captions)
    return data


# ---------------------------------------------------------------- Set 2 tracking


def handling_acceptance(rows) -> dict:
    """The handling-tracking acceptance (docs/design.md, "Studies"), Set 2 with C2: joints <= 0.7 deg max and <= 0.2 deg 95 % of the time; the load
    point <= 1 cm max and <= 0.5 cm 95 %; the max error with the heaviest payload within 20 %
    of that with the lightest (worst joint and load point)."""
    ok_joint = all(max(r["max_error_deg"]) <= 0.7 and max(r["p95_deg"]) <= 0.2 for r in rows)
    ok_cart = all(r["cart_max_cm"] <= 1.0 and r["cart_p95_cm"] <= 0.5 for r in rows)
    by_m = sorted(rows, key=lambda r: r["mass_kg"])
    light = [r for r in by_m if r["mass_kg"] == by_m[0]["mass_kg"]]
    heavy = [r for r in by_m if r["mass_kg"] == by_m[-1]["mass_kg"]]
    jl, jh = max(max(r["max_error_deg"]) for r in light), max(max(r["max_error_deg"]) for r in heavy)
    cl, ch = max(r["cart_max_cm"] for r in light), max(r["cart_max_cm"] for r in heavy)
    ratio_j = abs(jh - jl) / jl if jl > 0 else float("nan")
    ratio_c = abs(ch - cl) / cl if cl > 0 else float("nan")
    return {"joint_within_limits": ok_joint, "cartesian_within_limits": ok_cart,
            "heavy_vs_light_joint_change_pct": 100 * ratio_j, "heavy_vs_light_cart_change_pct": 100 * ratio_c,
            "heavy_within_20pct_of_light": bool(ratio_j <= 0.2 and ratio_c <= 0.2)}


def run_handling_tracking(recipe: dict, out: Path, jobs: int = 2, on_run=None) -> dict:
    """Set 2 with C2 (or the recipe's controller): joint and load-point tracking per payload."""
    _known(recipe, {"kind", "description", "scenario", "rig", "rig_seed", "seeds", "duration", "payloads",
                    "pick_time", "controller", "probe_time", "calibrate", "calibration_seed",
                    "calibration_scenario", "calibration_duration"})
    scenario = _get(recipe, "scenario", "handling", str)
    payloads = _get(recipe, "payloads", [2.5, 5.0], "num_list")
    seeds = _get(recipe, "seeds", [0], "int_list")
    pick = _get(recipe, "pick_time", 2.0, float)
    tp = _get(recipe, "probe_time", 40.0, float)
    ctrl = _get(recipe, "controller", "diarc", str)
    base = {"scenario": scenario, "rig": _get(recipe, "rig", "lab4dof", str),
            "rig_seed": _get(recipe, "rig_seed", None, int), "duration": _get(recipe, "duration", None, float),
            "controller": ctrl, "eval_from": 0.0, "probe_times": [tp]}
    cal = calibrate_rig(recipe, out) if ctrl != "pid" else None
    if cal:
        base["options"] = {"model_rig": cal["path"]}
    jl = [dict(base, seed=s, mass=m, schedule=f"0:0,{pick}:{m}", keep_series=s == seeds[0])
          for m in payloads for s in seeds]
    results = run_all(run_job, jl, jobs, on_run)
    kept = {f"{r['mass']:g} kg": r.pop("series") for r in results if "series" in r}
    rows = []
    for r in results:
        w = r["whole"]
        row = {"mass_kg": r["mass"], "seed": r["seed"], "max_error_deg": w["max_error_deg"], "p95_deg": w["p95_deg"],
               "cart_max_cm": w["cartesian"]["max_error_cm"], "cart_p95_cm": w["cartesian"]["p95_cm"],
               "cart_max_axis_cm": w["cart_max_axis_cm"], "cart_p95_axis_cm": w["cart_p95_axis_cm"]}
        e = r.get("estimate")
        if e and str(tp) in e["probes"]:
            p = e["probes"][str(tp)]
            row["m_hat_at_probe"] = p["m_hat"]
            row["estimate_abs_error_pct_at_probe"] = 100 * abs(p["m_hat"] - r["mass"]) / r["mass"]
            row["final_kg"] = e["final_kg"]
        rows.append(row)
    acc = handling_acceptance(rows)
    who = LABELS.get(ctrl, ctrl)
    title = f"Set 2 (handling) with {who} on the simulated rig: {scenario}"
    intro = (f"Payload picked at {pick:g} s; " + ("the controller's model and estimator use the rig file "
             "calibrated on an empty-arm run; " if cal else "the nominal rig file; ")
             + "figures over the whole run; the load point's error is "
             "|p(q) - p(qref)| (per-axis maxima beside it).")
    tab = _table("Tracking and estimate per payload and seed",
                 ["Mass kg", "Seed", "Joint max abs(e) j1..j4 (deg)", "95 % of abs(e) j1..j4 (deg)",
                  "Load point max (cm)", "95 % (cm)", "Max x/y/z (cm)", f"m_hat at {tp:g} s", "Error %"],
                 [[_f(r["mass_kg"], ".1f"), r["seed"], ", ".join(_f(x) for x in r["max_error_deg"]),
                   ", ".join(_f(x) for x in r["p95_deg"]), _f(r["cart_max_cm"]), _f(r["cart_p95_cm"]),
                   "/".join(_f(x, ".2f") for x in r["cart_max_axis_cm"]), _f(r.get("m_hat_at_probe")),
                   _f(r.get("estimate_abs_error_pct_at_probe"), ".1f")] for r in rows])
    verdict = ("Acceptance: joints <= 0.7 deg and 95 % <= 0.2 deg: "
               + ("yes" if acc["joint_within_limits"] else "NO")
               + "; load point <= 1 cm and 95 % <= 0.5 cm: " + ("yes" if acc["cartesian_within_limits"] else "NO")
               + f"; heaviest vs lightest max error change: joints {_f(acc['heavy_vs_light_joint_change_pct'], '.1f')} %, "
               f"load point {_f(acc['heavy_vs_light_cart_change_pct'], '.1f')} % (<= 20 %: "
               + ("yes" if acc["heavy_within_20pct_of_light"] else "NO") + ")")
    figures = {"tracking_errors": figure_joint_errors_compare(
        kept, f"Joint tracking error of {who} per payload on {scenario}, noise seed {seeds[0]}")}
    captions = {"tracking_errors": f"Tracking error e = q - q_ref per joint, deg, with each payload "
                                   f"(picked at {pick:g} s; noise seed {seeds[0]})"}
    sections = [Section("Tracking per payload", text=intro, tables=[tab]),
                Section("Acceptance", text=verdict, figures=["tracking_errors"])]
    data = {"kind": "handling_tracking", "recipe": recipe.get("_source"), "scenario": scenario, "calibration": cal,
            "controller": ctrl, "rows": rows, "acceptance": acc, "rigs": {"nominal": {"acceptance": acc}}}
    write_study(out, "handling_tracking", title, sections, data, figures, captions)
    return data


# ---------------------------------------------------------------- section 4 over machines


def rigs_acceptance(table: dict, sat: dict) -> dict:
    """Per rig and payload (docs/tuning.md): C2 <= 0.2 deg on every joint, C2 < C1 on every joint,
    C2 cuts C3's max by >= 25 % on joints 2-4, no valve at +-u_max more than 5 % of the time.

    table : {"C1"|"C2"|"C3": {"max_error_deg": [4]}};  sat : {label: worst per-joint saturation fraction}
    """
    c1, c2, c3 = (np.array(table[k]["max_error_deg"]) for k in ("C1", "C2", "C3"))
    red3 = [_reduction(a, b) for a, b in zip(c2, c3)]
    red1 = [_reduction(a, b) for a, b in zip(c2, c1)]
    checks = {"c2_le_0.2deg": bool(np.all(c2 <= 0.2)), "c2_lt_c1": bool(np.all(c2 < c1)),
              "c2_cuts_c3_25pct_j2_4": all(r >= 25.0 for r in red3[1:]),
              "saturation_le_5pct": all(v <= 0.05 for v in sat.values())}
    return {**checks, "all": all(checks.values()), "reduction_vs_c3_pct": red3, "reduction_vs_c1_pct": red1,
            "worst_saturation": sat}


def verify_gain_sets(files: dict, out: Path, jobs: int, on_run=None, duration: float = VERIFY_DURATION) -> dict:
    """Per rig: ``hydrolog tune --verify`` on ``files[rig]``, the file C2's model is built on (the
    calibrated one when there is one), its gains file written to ``out/rig_NAME/tuned_gains.toml``;
    {rig: {"path", "check"}}."""
    rigs = list(files)
    per = {r: verify_jobs(files[r], duration=duration) for r in rigs}
    flat = [j for r in rigs for j in per[r]]
    results = iter(run_all(run_verify_job, flat, jobs, on_run))
    common = dict(read_toml(DEFAULT_CONFIG, "controllers", "controller config")[0].get("common", {}))
    found = {}
    for r in rigs:
        check = choose(per[r], [next(results) for _ in per[r]])
        path = out / f"rig_{files[r].name}" / "tuned_gains.toml"
        write_text_atomic(path, tuned_config_toml(files[r], common, raise_free_zero=check.raise_free_zero,
                                                  notes=check.notes()))
        found[r] = {"path": str(path), "check": check}
    return found


def c3_carries_payload(torque, d1_max) -> list[bool]:
    """Per joint: does the payload's gravity torque fit under the robust bound d1_max?

    C3 has no payload in its model (theta_1 = 0), but its d1_hat integrates any torque the model
    misses up to d1_max (eq. 25), so where the payload's torque fits under that bound C3 carries it
    after d1_hat has wound up, and C2's lead over C3 there is not payload compensation.

    torque : shape (4,), N m, max |G(q, m_t) - G(q, 0)| over the run;  d1_max : shape (4,), N m
    """
    return [bool(a <= b) for a, b in zip(torque, d1_max)]


def c3_payload_share(torque, d1_max) -> list[float]:
    """Per joint: the share (0..1) of the payload's worst gravity torque that fits under d1_max,
    ``min(1, d1_max / torque)`` (1 where the payload puts no torque on the joint): how much of it
    C3's d1_hat may take up (eq. 25), the rest left to its feedback.

    torque : shape (4,), N m;  d1_max : shape (4,), N m
    """
    return [1.0 if not a > 0 else float(min(1.0, b / a)) for a, b in zip(torque, d1_max)]


def _short_cuts(joints, torque, d1_max, extra, why: str) -> str:
    """The verdict's clause for the joints (0-based) whose C2-vs-C3 cut falls short: each one's payload
    torque and bound (N m) with ``extra[j]`` after it, then ``why``."""
    return ("; where the cut falls short (" + ", ".join(
        f"joint {j + 1}: payload torque at most {_f(torque[j], '.1f')} N m, d1_max {_f(d1_max[j], '.1f')} N m{extra[j]}"
        for j in joints) + ") " + why)


def _rig_name(rig) -> str:
    from hydrolog.rig import load_rig

    return load_rig(rig).name


def run_controllers_rigs(recipe: dict, out: Path, jobs: int = 2, on_run=None) -> dict:
    """Section 4 over differently built rigs: per rig and payload, C1 / C2 / C3 with gains derived
    from each rig file (docs/tuning.md), in Table 2's form; on the reference rig the hand-tuned C2
    beside the derived one; and the joint-1 scenario's C2 vs C3 on every rig."""
    _known(recipe, {"kind", "description", "rigs", "scenario", "load_masses", "seeds", "duration",
                    "eval_from_s", "reference_rig", "joint1_scenario", "joint1_duration", "calibrate",
                    "calibration_seed", "calibration_scenario", "calibration_duration", "rig_seed", "verify_gains",
                    "verify_duration"})
    rigs = _get(recipe, "rigs", ["lab4dof"], "str_list")
    verify = _get(recipe, "verify_gains", False, bool)
    verify_s = _get(recipe, "verify_duration", VERIFY_DURATION, float)
    rig_seed = _get(recipe, "rig_seed", None, int)  # the physical machine drawn from each rig file (None: the lab's)
    scenario = _get(recipe, "scenario", "paper_sim", str)
    masses = _get(recipe, "load_masses", [5.0, 10.0], "num_list")
    seeds = _get(recipe, "seeds", [0], "int_list")
    duration = _get(recipe, "duration", None, float)
    eval_from = _get(recipe, "eval_from_s", 0.0, float)
    ref = _get(recipe, "reference_rig", None, str)
    j1_scen = _get(recipe, "joint1_scenario", None, str)
    j1_dur = _get(recipe, "joint1_duration", None, float)
    if ref is not None and ref not in rigs:
        raise ConfigError(f"{recipe.get('_source')}: 'reference_rig' must be one of 'rigs'")
    models = {}
    for r in rigs:
        sub = out / f"rig_{_rig_name(r)}"
        sub.mkdir(exist_ok=True)
        cal = calibrate_rig(dict(recipe, rig=r), sub)
        models[r] = {"model_rig": cal["path"]} if cal else {}
    # ``verify_gains``: each rig's set as ``hydrolog tune --verify`` writes it for the file C2's model is
    # built on (the rule's raised d2_hat zero checked on that file's simulated machines), else the rule's
    model_files = {r: load_rig(models[r].get("model_rig", r)) for r in rigs}  # what C2's model is built on
    checks = verify_gain_sets(model_files, out, jobs, on_run, verify_s) if verify else {}
    diarc_opts = lambda r: {"gains": "derived", **models[r], **({"config": checks[r]["path"]} if r in checks else {})}  # noqa: E731
    jl = []
    for r in rigs:
        base = {"scenario": scenario, "rig": r, "rig_seed": rig_seed, "duration": duration, "eval_from": eval_from,
                "rig_key": r}
        for m in masses:
            for s in seeds:
                keep = s == seeds[0] and m == masses[-1]
                jl.append(dict(base, controller="pid", seed=s, mass=m, schedule=f"0:{m}", keep_series=keep,
                               options={"gains": "derived"}, estimate=False))
                for c in ("diarc", "diarc-noload"):
                    jl.append(dict(base, controller=c, seed=s, mass=m, schedule=f"0:{m}", options=diarc_opts(r),
                                   keep_series=keep, estimate=False, payload_torque=c == "diarc-noload"))
                if r == ref:
                    jl.append(dict(base, controller="diarc", seed=s, mass=m, schedule=f"0:{m}", label="hand",
                                   options={"gains": "retuned", **models[r]}, estimate=False))
        if j1_scen:
            for c in ("pid", "diarc", "diarc-noload"):
                jl.append(dict(base, scenario=j1_scen, duration=j1_dur, controller=c, seed=seeds[0], label="joint1",
                               options=diarc_opts(r) if c != "pid" else {"gains": "derived"}, keep_series=True,
                               estimate=False))
    results = run_all(run_job, jl, jobs, on_run)
    # the bound d1_max C2 and C3 run with on each rig (derived from the file their model is built on)
    d1_max = {r: derive_diarc(model_files[r]).d1_max for r in rigs}

    from hydrolog.report.render import Section

    per_rig, sections, figures, captions = {}, [], {}, {}
    for r in rigs:
        name = _rig_name(r)
        mine = [x for x in results if x.get("rig_key") == r]
        entry = {"masses": {}}
        rows, red_rows = [], []
        for m in masses:
            runs = [x for x in mine if x.get("label") is None and x["mass"] == m]
            table = {LABELS[c]: _aggregate([x for x in runs if x["controller"] == c]) for c in LABELS}
            sat = {LABELS[c]: float(max(max(x["plant"]["saturation_fraction"]) for x in runs if x["controller"] == c))
                   for c in LABELS}
            acc = rigs_acceptance(table, sat)
            torque = np.max([x["payload_torque_nm"] for x in runs if x["controller"] == "diarc-noload"], 0)
            carried = c3_carries_payload(torque, d1_max[r])
            share = c3_payload_share(torque, d1_max[r])
            entry["masses"][str(m)] = {"table2": table, "acceptance": acc, "payload_torque_nm": torque.tolist(),
                                       "d1_max_nm": list(d1_max[r]), "c3_carries_payload": carried,
                                       "c3_payload_share_under_d1_max": share}
            for lab in ("C1", "C2", "C3"):
                d = table[lab]
                for j in range(4):
                    rows.append([f"{m:g}" if lab == "C1" and j == 0 else "", lab if j == 0 else "", f"Joint-{j + 1}",
                                 _f(d["max_error_deg"][j]), _f(d["rmse_deg"][j], ".4f"), _f(d["iae_deg_s"][j])])
            red_rows.append([f"{m:g}", "vs C3"] + [_f(x, ".1f") for x in acc["reduction_vs_c3_pct"]])
            red_rows.append([f"{m:g}", "vs C1"] + [_f(x, ".1f") for x in acc["reduction_vs_c1_pct"]])
            verdict = (f"{m:g} kg: C2 <= 0.2 deg {'yes' if acc['c2_le_0.2deg'] else 'NO'}; C2 < C1 "
                       f"{'yes' if acc['c2_lt_c1'] else 'NO'}; C2 cuts C3 >= 25 % on j2-4 "
                       f"{'yes' if acc['c2_cuts_c3_25pct_j2_4'] else 'NO'}; valves at +-u_max <= 5 % "
                       f"{'yes' if acc['saturation_le_5pct'] else 'NO'} (worst "
                       + ", ".join(f"{k} {100 * v:.1f} %" for k, v in sat.items()) + ")")
            low = [j for j in (1, 2, 3) if acc["reduction_vs_c3_pct"][j] < 25.0]
            partly = [j for j in low if not carried[j]]
            if partly:
                under = [f", {100 * x:.0f} % of it under the bound" for x in share]
                verdict += _short_cuts(partly, torque, d1_max[r], under,
                                       "C3's robust integral d1_hat (eq. 25) may take up that share of the payload's "
                                       "torque and its feedback the rest")
            short = [j for j in low if carried[j]]
            if short:
                verdict += _short_cuts(short, torque, d1_max[r], [""] * 4,
                                       "the payload's gravity torque fits under d1_max, so C3's robust integral d1_hat "
                                       "(eq. 25) carries the payload there and the cut measures the rest (friction, "
                                       "valves), not the payload compensation")
            entry["masses"][str(m)]["verdict"] = verdict
        texts = [entry["masses"][str(m)]["verdict"] for m in masses]
        if r in checks:
            c = checks[r]["check"]
            entry["gain_check"] = {**c.to_dict(), "gains_file": checks[r]["path"]}
            texts.insert(0, " ".join(c.notes()))
        tables = [_table(f"{name}: tracking per joint on {scenario} (Table 2's form), derived gains",
                         ["Mass kg", "Controller", "Angle", "Max error (deg)", "RMSE (deg)", "IAE (deg s)"], rows),
                  _table(f"{name}: reduction of C2's max error (%)",
                         ["Mass kg", "", "Joint-1", "Joint-2", "Joint-3", "Joint-4"], red_rows)]
        hand = [x for x in mine if x.get("label") == "hand"]
        if hand:
            cmp_rows, worst = [], []
            for m in masses:
                h = _aggregate([x for x in hand if x["mass"] == m])["max_error_deg"]
                d = entry["masses"][str(m)]["table2"]["C2"]["max_error_deg"]
                rel = [100 * (a - b) / b for a, b in zip(d, h)]
                worst.append(max(rel))
                cmp_rows.append([f"{m:g}", ", ".join(_f(x) for x in h), ", ".join(_f(x) for x in d),
                                 ", ".join(_f(x, "+.1f") for x in rel)])
                entry["masses"][str(m)]["hand_c2_max_error_deg"] = h
                entry["masses"][str(m)]["derived_vs_hand_pct"] = rel
            entry["derived_within_20pct_of_hand"] = bool(max(worst) <= 20.0)
            tables.append(_table(f"{name}: C2 with the hand-tuned set against C2 with the derived set",
                                 ["Mass kg", "Hand-tuned max j1..j4 (deg)", "Derived max j1..j4 (deg)",
                                  "Derived vs hand (%)"], cmp_rows))
            texts.append("Derived C2 at most 20 % above the hand-tuned C2 on every joint: "
                         + ("yes" if entry["derived_within_20pct_of_hand"] else "NO"))
        j1 = [x for x in mine if x.get("label") == "joint1"]
        if j1:
            by = {LABELS[x["controller"]]: x for x in j1}
            e = {k: v["whole"]["max_error_deg"] for k, v in by.items()}
            margin = _reduction(e["C2"][0], e["C3"][0])
            entry["joint1"] = {"scenario": j1_scen, "max_error_deg": e, "c2_vs_c3_joint1_pct": margin,
                               "worst_saturation": {k: max(v["plant"]["saturation_fraction"]) for k, v in by.items()}}
            tables.append(_table(f"{name}: joint 1 where the payload matters ({j1_scen}, 10 kg)",
                                 ["Controller", "Max error j1..j4 (deg)"],
                                 [[k, ", ".join(_f(x) for x in e[k])] for k in ("C1", "C2", "C3")]))
            texts.append(f"{j1_scen}: C2 cuts C3's joint-1 max error by {_f(margin, '.1f')} % "
                         f"({_f(e['C2'][0])} against {_f(e['C3'][0])} deg)")
            key = f"joint1_{name}"
            figures[key] = figure_joint_errors_compare({k: v.pop("series") for k, v in by.items() if "series" in v},
                                                       f"{name}: tracking error on {j1_scen}")
            captions[key] = f"{name}: e = q - q_ref per joint, deg, C1 / C2 / C3 on {j1_scen}"
        kept = {LABELS[x["controller"]]: x.pop("series") for x in mine if "series" in x and x.get("label") is None}
        if kept:
            key = f"tracking_{name}"
            figures[key] = figure_joint_errors_compare(kept, f"{name}: tracking error on {scenario}, {masses[-1]:g} kg")
            captions[key] = f"{name}: e = q - q_ref per joint, deg, C1 / C2 / C3 on {scenario} with {masses[-1]:g} kg"
        entry["all"] = all(v["acceptance"]["all"] for v in entry["masses"].values())
        entry["acceptance"] = {"all": entry["all"], **{f"{m:g} kg": entry["masses"][str(m)]["acceptance"] for m in masses}}
        if "derived_within_20pct_of_hand" in entry:
            entry["acceptance"]["derived_within_20pct_of_hand"] = entry["derived_within_20pct_of_hand"]
        if "joint1" in entry:
            entry["acceptance"]["joint1_c2_vs_c3_pct"] = entry["joint1"]["c2_vs_c3_joint1_pct"]
        per_rig[name] = entry
        sections.append(Section(f"Rig {name}", text="\n\n".join(texts), tables=tables,
                                figures=[k for k in (f"tracking_{name}", f"joint1_{name}") if k in figures]))
    intro = (f"C1 / C2 / C3 on {len(rigs)} rig files ({', '.join(per_rig)}), {scenario} with "
             f"{', '.join(f'{m:g}' for m in masses)} kg, noise seeds {seeds}, the lab's rig draw of each file, "
             + ("DIARC's model and estimator on each rig's file calibrated from an empty-arm C1 run; " if any(models.values())
                else "the nominal rig files; ")
             + "C2 and C3 with the gains derived from each rig file (hydrolog tune, docs/tuning.md), C1 with "
               "the PID set derived by the same rule on every rig (on lab4dof it matches pid.toml's hand-tuned set on joint 1 and beats it by 30-40 % on joints 2-4).  C3 is C2 with "
               "theta_1 = 0 in the control law and in its estimator (section 5.2).  Figures over t >= "
             f"{eval_from:g} s, max over seeds.")
    sections.insert(0, Section("Study", text=intro + "\n\nAll acceptance checks met on: "
                               + ", ".join(f"{k} {'yes' if v['all'] else 'NO'}" for k, v in per_rig.items())))
    for x in results:
        x.pop("series", None)
    data = {"kind": "controllers_rigs", "recipe": recipe.get("_source"), "scenario": scenario, "masses": masses,
            "seeds": seeds, "rig_seed": rig_seed, "joint1_scenario": j1_scen, "rigs": per_rig, "runs": results}
    write_study(out, "controllers_rigs", f"Section 4 over machines: {scenario} on {len(rigs)} rigs", sections,
                data, figures, captions)
    return data
