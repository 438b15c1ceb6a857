"""Estimation studies on the simulated rig, worked as a user works on a real machine.

Every study first runs one empty-arm calibration on the same physical rig (its own noise
seed), identifies it with :func:`hydrolog.estimation.calibrate.calibrate` and writes
``calibrated_rig.toml``; every payload run is then estimated with that rig file and, as a
second column, with the nominal rig file.  With C2 (``controller = "diarc"``, the *_diarc.toml
recipes) the estimator runs inside the controller, so each rig file gets its own closed-loop run
with that file as C2's model (:func:`closed_loop`); the column is then what C2 itself estimated.

kinds
-----
table3 : paper Set 1 (Table 3): payloads x seeds on a scenario; per payload the average,
    max, min, RMSE and SD of the settled estimate, the error % of avg / max / min (signed,
    estimate minus truth; ``abs_`` keys hold sizes), the convergence time, the worst single
    run, and the coverage of the 95 % interval: over the settled samples, and over every
    sample from :data:`COVERAGE_FROM_S` on, settled or not (a run that never settles counts).
load_changes : scenario-1 / scenario-2 (load_steps, load_switch): per load change the
    detection delay of the event and the re-convergence time of the new segment.
handling : Set 2: the estimate's error at 40 s (and from 40 s on) per payload and seed.

Output, through the report code (:mod:`hydrolog.studies.output`): ``<kind>.md``,
``<kind>.html`` (self-contained), ``<kind>.json`` and the figures' PNGs in the output folder
(Table 3: each run's settled estimate against the truth; load changes and handling: the
estimate with its band, the events and the transitions on one run per scenario or payload).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hydrolog.errors import ConfigError
from hydrolog.estimation import estimate_log, load_estimator_config
from hydrolog.estimation.calibrate import calibrate, calibration_notes
from hydrolog.io import read_log, write_log
from hydrolog.io.atomic import write_text_atomic
from hydrolog.metrics.segments import covered as in_interval
from hydrolog.report.render import Section
from hydrolog.rig import load_rig, rig_to_toml
from hydrolog.sim import simulate
from hydrolog.studies.output import (figure_estimate_errors, figure_payload_runs, recipe_value, series, table,
                                     write_study)
from hydrolog.studies.output import fmt as _f
from hydrolog.studies.runs import run_all

# ---------------------------------------------------------------- recipe helpers


_get = recipe_value

#: the second coverage figure counts every sample from this time on (the 10 s convergence target)
COVERAGE_FROM_S = 10.0


def _common(recipe):
    return {
        "rig": _get(recipe, "rig", "lab4dof", str),
        "rig_seed": _get(recipe, "rig_seed", None, int),
        "controller": _get(recipe, "controller", "pid", str),
        "estimator": _get(recipe, "estimator", None, str),
        "duration": _get(recipe, "duration", None, float),
        "calibration_seed": _get(recipe, "calibration_seed", 100, int),
        "calibration_scenario": _get(recipe, "calibration_scenario", "paper_p2p", str),
        "calibration_duration": _get(recipe, "calibration_duration", None, float),
        "log_cache": _get(recipe, "log_cache", None, str),
    }


def _resolve_rig_path(name):
    return load_rig(name).source


# ---------------------------------------------------------------- jobs (run in worker processes)


def calibrate_job(c: dict, out_dir: str) -> dict:
    """Simulate the empty-arm run, calibrate, write ``calibrated_rig.toml``; returns a report."""
    rig = load_rig(c["rig"])
    log = _simulate_cached({"scenario": c["calibration_scenario"], "rig": c["rig"], "controller": c["controller"],
                            "mass": 0.0, "duration": c["calibration_duration"], "rig_seed": c["rig_seed"],
                            "seed": c["calibration_seed"], "log_cache": c["log_cache"]}, rig)
    rig_out, rep = calibrate(log, rig, load_estimator_config(c["estimator"]))
    path = Path(out_dir) / "calibrated_rig.toml"
    header = (f"Calibrated by the study runner (hydrolog calibrate) from a simulated empty-arm run:\n"
              f"scenario {c['calibration_scenario']}, rig seed {c['rig_seed'] if c['rig_seed'] is not None else 'lab default'}, "
              f"noise seed {c['calibration_seed']}, {rep['samples']} samples.")
    if not rep["model_fit"]["fits"]:
        header += "\nWARNING: the starting rig file does not explain this run (docs/verdicts.md)."
    write_text_atomic(path, rig_to_toml(rig_out, header, calibration_notes(rep)))
    return {"path": str(path), **rep}


def _segment_payload(res, seg_index=0):
    seg = res.stats["segments"][seg_index]
    return seg


def _simulate_cached(job: dict, nominal):
    """simulate() the job's run, or read it back from ``job['log_cache']`` (a folder) if an
    earlier study wrote it there (the recipe's ``log_cache`` key: re-estimating is then cheap)."""
    import hashlib

    key = {k: job.get(k) for k in ("scenario", "rig", "controller", "mass", "load_schedule", "duration",
                                   "rig_seed", "seed")}
    options = None
    if job.get("model_rig"):
        # closed loop: the controller (DIARC) models the arm, and runs its estimator, on this rig
        # file; the cache key holds the file's content, not only its name
        options = {"model_rig": job["model_rig"]}
        key["model_rig"] = hashlib.sha1(Path(job["model_rig"]).read_bytes()).hexdigest()
    path = None
    if job.get("log_cache"):
        h = hashlib.sha1(json.dumps(key, sort_keys=True, default=str).encode()).hexdigest()[:12]
        path = Path(job["log_cache"]) / f"{job['scenario']}_{job.get('mass')}_{job['seed']}_{h}.csv"
        if path.exists():
            return read_log(path)
    log = simulate(job["scenario"], rig=nominal, controller=job["controller"], load_mass=job.get("mass"),
                   load_schedule=job.get("load_schedule"), duration=job.get("duration"),
                   rig_seed=job.get("rig_seed"), seed=job["seed"], controller_options=options)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_log(log, path)
    return log


def closed_loop(job: dict) -> bool:
    """True when the study's controller carries the estimator in its loop (DIARC: ``diarc``).

    Then every rig file of the study gets its own run with that file as the controller's model
    (``model_rig``), so each column is the estimate the controller itself had; C1 and C3 do not
    use it (C3 holds only the payload at 0, its friction estimates act); C1 runs once for all files.
    """
    return str(job.get("controller", "")).startswith("diarc")


def run_job(job: dict) -> dict:
    """Simulate one run and estimate it with every rig file of ``job['rigs']``.

    Returns the per-rig segments, events, excitation, the settled samples of each segment
    (for pooled Table 3 statistics) and the estimate sampled at ``job['probe_times']``.
    """
    nominal = load_rig(job["rig"])
    closed = closed_loop(job)
    log = None if closed else _simulate_cached(job, nominal)
    cfg = load_estimator_config(job.get("estimator"))
    out = {k: job.get(k) for k in ("scenario", "mass", "seed", "rig_seed")}
    out["by_rig"] = {}
    out["closed_loop"] = closed
    for label, path in job["rigs"].items():
        if closed:
            # the estimator inside the controller: one closed-loop run per rig file, the controller's
            # model and estimator on that file; estimate_log on its log gives exactly the estimate
            # the controller used (replay fidelity, tests/test_replay.py)
            log = _simulate_cached({**job, "model_rig": path}, nominal)
        mt = log.frame["m_true"].to_numpy(float)
        changes = [float(log.t[i]) for i in np.nonzero(np.abs(np.diff(mt)) > 1e-9)[0] + 1]
        out["changes"] = changes
        out["masses"] = [float(mt[0])] + [float(mt[np.searchsorted(log.t, c)]) for c in changes]
        res = estimate_log(log, load_rig(path), cfg)
        segs = res.stats["segments"]
        settled, late = [], []
        for s in segs:
            i0 = int(np.searchsorted(res.t, s["t_start_s"]))
            i1 = int(np.searchsorted(res.t, s["t_end_s"])) + 1
            k1 = int(np.searchsorted(res.t, s["t_start_s"] + COVERAGE_FROM_S - 1e-9))
            m = s.get("true_mass_kg")
            late.append(None if m is None or k1 >= i1 else {
                "n": i1 - k1, "covered": int(np.sum(in_interval(res.m_lo[k1:i1], res.m_hi[k1:i1], m, tol=1e-12)))})
            if s["settled"]:
                k0 = int(np.searchsorted(res.t, s["t_start_s"] + s["convergence_s"] - 1e-9))
                settled.append({"m_hat": res.m_hat[k0:i1].tolist(),
                                "covered": int(np.sum(in_interval(res.m_lo[k0:i1], res.m_hi[k0:i1],
                                                                  s["true_mass_kg"], tol=1e-12)))})
            else:
                settled.append(None)
        probes = {}
        for tp in job.get("probe_times", []):
            k = int(np.searchsorted(res.t, tp))
            if k < len(res.t):
                probes[str(tp)] = {"m_hat": float(res.m_hat[k]),
                                   "max_abs_err_after": float(np.max(np.abs(res.m_hat[k:] - mt[k:])))}
        out["by_rig"][label] = {
            "segments": segs, "settled": settled, "late": late, "events": res.events, "probes": probes,
            "verdict": res.stats["verdict"], "warnings": res.stats["warnings"],
            "excitation": res.stats["excitation"], "final_kg": res.stats["mass_kg"],
            "samples_per_s": res.stats["samples_per_s"],
            "skipped": res.stats["skipped_samples"] + res.stats["dropped_samples"],
        }
        if job.get("keep_series") == label:  # for the study's figure; not in the JSON
            out["series"] = series(res.t, m_hat=res.m_hat, m_lo=res.m_lo, m_hi=res.m_hi,
                                   m_true=log.frame["m_true"].to_numpy(float))
            out["series"].update(label=label, segments=segs, events=[
                float(e["t"]) for e in res.events if e.get("kind", "load_change") == "load_change" and "t" in e])
    return out


def _prepare(recipe, out: Path, jobs: int):
    c = _common(recipe)
    if c["log_cache"] and not Path(c["log_cache"]).is_absolute():
        c["log_cache"] = str(out / c["log_cache"])  # relative to the output folder
    cal = calibrate_job(c, str(out))
    rigs = {"calibrated": cal["path"], "nominal": _resolve_rig_path(c["rig"])}
    return c, cal, rigs


# ---------------------------------------------------------------- writers


def _strip(results):
    """Per-run figures without the sample arrays (for the JSON)."""
    slim = []
    for r in results:
        rr = {k: v for k, v in r.items() if k not in ("by_rig", "series")}
        rr["by_rig"] = {lab: {k: v for k, v in d.items() if k != "settled"} for lab, d in r["by_rig"].items()}
        slim.append(rr)
    return slim


# ---------------------------------------------------------------- table3


def table3_rows(results, label: str, payloads):
    """Aggregate runs into Table 3 rows for one rig file ``label``."""
    rows = []
    for m in payloads:
        runs = [r for r in results if abs(r["mass"] - m) < 1e-9]
        avgs, conv, pooled = [], [], []
        covered = n_settled = never = late_cov = late_n = 0
        verdicts: dict[str, int] = {}
        for r in runs:
            d = r["by_rig"][label]
            seg = d["segments"][0]
            st = d["settled"][0]
            lt = (d.get("late") or [None])[0]
            if lt is not None:
                late_cov += lt["covered"]
                late_n += lt["n"]
            if d.get("verdict"):
                verdicts[d["verdict"]] = verdicts.get(d["verdict"], 0) + 1
            if st is None:
                never += 1
                continue
            x = np.asarray(st["m_hat"])
            pooled.append(x)
            avgs.append(float(x.mean()))
            conv.append(seg["convergence_s"])
            covered += st["covered"]
            n_settled += len(x)
        finals = [r["by_rig"][label]["final_kg"] for r in runs]
        row = {"mass_kg": m, "runs": len(runs), "never_settled": never,
               "final_mean_kg": float(np.mean(finals)) if finals else None,
               "final_worst_kg": max(finals, key=lambda f: abs(f - m)) if finals else None,
               "coverage_from_10s": late_cov / late_n if late_n else None, "samples_from_10s": late_n,
               "verdicts": verdicts}
        if pooled:
            x = np.concatenate(pooled)
            avg, mx, mn = float(np.mean(avgs)), float(x.max()), float(x.min())
            pct = (lambda v: (v - m) / m * 100.0) if m > 0 else (lambda v: None)  # signed
            worst = max(avgs, key=lambda a: abs(a - m))
            row.update({
                "avg_kg": avg, "max_kg": mx, "min_kg": mn,
                "rmse_kg": float(np.sqrt(np.mean((x - m) ** 2))), "sd_kg": float(x.std()),
                "error_avg_pct": pct(avg), "error_max_pct": pct(mx), "error_min_pct": pct(mn),
                "abs_error_avg_pct": None if m <= 0 else abs(pct(avg)),
                "convergence_mean_s": float(np.mean(conv)), "convergence_max_s": float(np.max(conv)),
                "worst_run_avg_kg": worst, "worst_run_error_pct": pct(worst),
                "worst_run_abs_error_pct": None if m <= 0 else abs(pct(worst)),
                "worst_run_abs_error_kg": abs(worst - m), "coverage": covered / n_settled,
                "settled_samples": n_settled,
            })
        rows.append(row)
    return rows


def table3_acceptance(rows) -> dict:
    """The issue's Table 3 targets, checked on the rows of one rig file.

    Each ``<point>`` has a ``<point>_why``: the sentence that says why it holds or not (a
    point can fail on runs that never settled while every settled figure is inside it).
    """
    ok = {r["mass_kg"]: r for r in rows}
    empty = [r for r in rows if r["mass_kg"] == 0]
    loaded = [r for r in rows if r["mass_kg"] > 0 and "avg_kg" in r]
    never = sum(r["never_settled"] for r in rows)
    never_loaded = sum(r["never_settled"] for r in rows if r["mass_kg"] > 0)
    cov_n = sum(r.get("settled_samples", 0) for r in rows)
    cov = (sum(r["coverage"] * r["settled_samples"] for r in rows if "coverage" in r) / cov_n) if cov_n else None
    late_n = sum(r.get("samples_from_10s") or 0 for r in rows)
    late = (sum((r["coverage_from_10s"] or 0.0) * r["samples_from_10s"] for r in rows if r.get("samples_from_10s"))
            / late_n) if late_n else None
    worst_avg = max((r["abs_error_avg_pct"] for r in loaded), default=None)
    worst_run = max((r["worst_run_abs_error_pct"] for r in loaded), default=None)
    conv_max = max((r["convergence_max_s"] for r in rows if "avg_kg" in r), default=None)
    unsettled = f"{never_loaded} loaded run(s) never settled within 5 % of the truth"
    acc = {
        "avg_error_le_2pct": bool(loaded) and worst_avg <= 2.0,
        "worst_abs_error_avg_pct": worst_avg,
        # a run that never settles is off
        "no_run_off_by_gt_5pct": bool(loaded) and worst_run <= 5.0 and not never_loaded,
        "worst_run_abs_error_pct": worst_run,
        "empty_within_0p1kg": bool(empty) and all(abs(r["avg_kg"]) <= 0.1 and r["worst_run_abs_error_kg"] <= 0.1
                                                   and r["never_settled"] == 0 for r in empty),
        "empty_avg_kg": empty[0].get("avg_kg") if empty else None,
        "empty_final_worst_kg": empty[0].get("final_worst_kg") if empty else None,
        "convergence_le_10s": never == 0 and conv_max is not None and conv_max <= 10.0,
        "convergence_max_s": conv_max,
        "never_settled_runs": never,
        "coverage": cov,
        "coverage_ge_90pct": cov is not None and cov >= 0.9,
        "coverage_from_10s": late,
        "_masses": list(ok),
    }
    why = {}
    if not loaded:
        why["avg_error_le_2pct"] = "no loaded payload settled in any run"
    else:
        why["avg_error_le_2pct"] = f"worst error of the average {worst_avg:.2f} %" + (
            f" ({unsettled}; not counted)" if never_loaded else "")
    if not loaded:
        why["no_run_off_by_gt_5pct"] = "no loaded payload settled in any run"
    elif worst_run > 5.0:
        why["no_run_off_by_gt_5pct"] = f"the worst settled run is {worst_run:.2f} % off"
    elif never_loaded:
        why["no_run_off_by_gt_5pct"] = (f"every settled run is within 5 % (worst {worst_run:.2f} %), but "
                                        f"{unsettled}, so it stayed more than 5 % off")
    else:
        why["no_run_off_by_gt_5pct"] = f"worst settled run {worst_run:.2f} %"
    why["empty_within_0p1kg"] = (f"settled average {_f(acc['empty_avg_kg'])} kg, worst final "
                                 f"{_f(acc['empty_final_worst_kg'])} kg"
                                 + (f", {empty[0]['never_settled']} empty run(s) never settled"
                                    if empty and empty[0]["never_settled"] else ""))
    why["convergence_le_10s"] = (f"max {_f(conv_max, '.2f')} s over the settled runs"
                                 + (f"; {never} run(s) never settled" if never else ""))
    why["coverage_ge_90pct"] = (f"{_f(cov * 100 if cov is not None else None, '.1f')} % of the settled samples; "
                                f"{_f(late * 100 if late is not None else None, '.1f')} % of every sample from "
                                f"{COVERAGE_FROM_S:g} s on, settled or not")
    acc.update({f"{k}_why": v for k, v in why.items()})
    return acc


def _pct(x):
    return None if x is None else 100.0 * x


def run_table3(recipe: dict, out: Path, jobs: int = 2, on_run=None) -> dict:
    """Paper Set 1 / Table 3 on the simulated rig; writes table3.md and table3.json."""
    c, cal, rigs = _prepare(recipe, out, jobs)
    scenario = _get(recipe, "scenario", "paper_p2p", str)
    payloads = _get(recipe, "payloads", [0.0, 2.5, 5.0, 7.5], "num_list")
    seeds = _get(recipe, "seeds", list(range(1, 11)), "int_list")
    jl = [{"scenario": scenario, "mass": m, "seed": s, "rigs": rigs, **c} for m in payloads for s in seeds]
    results = run_all(run_job, jl, jobs, on_run)
    data = {"kind": "table3", "recipe": recipe.get("_source"), "scenario": scenario,
            "rig_seed": c["rig_seed"], "seeds": seeds, "calibration": cal, "rigs": {}}
    title = f"Table 3 on the simulated rig: {scenario}, {len(seeds)} noise seeds per payload"
    sections = [Section("Setup", text=f"Rig seed: {c['rig_seed'] if c['rig_seed'] is not None else 'the lab default'}; "
                        f"controller {c['controller']}; calibration run seed {c['calibration_seed']} -> "
                        f"`{Path(cal['path']).name}`.")]
    headers = ["Mass kg", "Avg. kg", "Max. kg", "Min. kg", "RMSE kg", "SD kg", "Error % (Avg./Max./Min.)",
               "Conv. s (mean/max)", "Worst run kg (err %)",
               f"95 % coverage (settled / from {COVERAGE_FROM_S:g} s)", "Never settled",
               "Final kg (mean/worst)"]
    for label in rigs:
        rows = table3_rows(results, label, payloads)
        acc = table3_acceptance(rows)
        data["rigs"][label] = {"rows": rows, "acceptance": acc}
        trs = []
        for r in rows:
            fin = f"{_f(r['final_mean_kg'])}/{_f(r['final_worst_kg'])}"
            if "avg_kg" not in r:
                trs.append([_f(r["mass_kg"], ".1f")] + ["-"] * 8
                           + [f"- / {_f(_pct(r['coverage_from_10s']), '.1f')} %", r["never_settled"], fin])
                continue
            err = "/".join(_f(r[k], "+.2f") if r[k] is not None else "-" for k in
                           ("error_avg_pct", "error_max_pct", "error_min_pct"))
            trs.append([_f(r["mass_kg"], ".1f"), _f(r["avg_kg"]), _f(r["max_kg"]), _f(r["min_kg"]),
                        _f(r["rmse_kg"]), _f(r["sd_kg"]), err,
                        f"{_f(r['convergence_mean_s'], '.2f')}/{_f(r['convergence_max_s'], '.2f')}",
                        f"{_f(r['worst_run_avg_kg'])} ({_f(r['worst_run_error_pct'], '+.2f')})",
                        f"{r['coverage'] * 100:.1f} % / {_f(_pct(r['coverage_from_10s']), '.1f')} %",
                        r["never_settled"], fin])
        sections.append(Section(f"{label} rig file", tables=[table(f"Table 3's form, {label} rig file", headers, trs)]))
        points = (("avg_error_le_2pct", "error of the average <= 2 %"),
                  ("no_run_off_by_gt_5pct", "no run's settled average off by > 5 %"),
                  ("empty_within_0p1kg", "empty arm within 0.1 kg"),
                  ("convergence_le_10s", "convergence <= 10 s"),
                  ("coverage_ge_90pct", "95 % interval holds the truth in >= 90 % of settled samples"))
        sections.append(Section(f"Acceptance, {label} rig file", level=3, text="\n\n".join(  # one paragraph each
            f"- {text}: {'yes' if acc[key] else 'no'}, {acc[key + '_why']}" for key, text in points)))
    groups = {}
    for label in rigs:
        settled = [(r["mass"], float(np.mean(r["by_rig"][label]["settled"][0]["m_hat"]))) for r in results
                   if r["by_rig"][label]["settled"][0] is not None]
        never = [(r["mass"], r["by_rig"][label]["final_kg"]) for r in results
                 if r["by_rig"][label]["settled"][0] is None]
        for name, pts in ((f"{label} rig file", settled), (f"{label}: never settled (final)", never)):
            if pts:
                groups[name] = tuple(np.array(v, float) for v in zip(*pts))
    figures = {"estimate_vs_truth": figure_estimate_errors(
        groups, f"Settled payload estimate per run against the truth ({scenario})")}
    captions = {"estimate_vs_truth": "Average of each run's settled estimate minus the true payload, kg, per rig "
                                     "file (runs that never settled: their final estimate); shaded: "
                                     "max(5 % of m, 0.1 kg)"}
    sections.append(Section("Settled estimate per run", figures=["estimate_vs_truth"]))
    data["runs"] = _strip(results)
    write_study(out, "table3", title, sections, data, figures, captions)
    return data


# ---------------------------------------------------------------- load changes


def change_figures(run: dict, label: str, window: float = 2.0) -> list[dict]:
    """Per m_true change of one run: detection delay (first event within ``window`` s after
    the change) and the re-convergence time of the segment that starts there."""
    d = run["by_rig"][label]
    ev = [e["t"] for e in d["events"]]
    out = []
    for k, tc in enumerate(run["changes"]):
        hits = [t for t in ev if tc - 1e-9 <= t <= tc + window]
        seg = d["segments"][k + 1] if k + 1 < len(d["segments"]) else None
        out.append({"t_change": tc, "from_kg": run["masses"][k], "to_kg": run["masses"][k + 1],
                    "delay_s": (hits[0] - tc) if hits else None,
                    "detected_within_1s": bool(hits) and hits[0] - tc <= 1.0,
                    "reconvergence_s": None if seg is None else seg["convergence_s"],
                    "reconverged_within_10s": seg is not None and seg["convergence_s"] is not None
                    and seg["convergence_s"] <= 10.0})
    matched = {h for c in run["changes"] for h in ev if c - 1e-9 <= h <= c + window}
    for o in out:
        o["false_alarms_in_run"] = len([t for t in ev if t not in matched])
    return out


def run_load_changes(recipe: dict, out: Path, jobs: int = 2, on_run=None) -> dict:
    """Scenario-1/2: detection delay and re-convergence per load change; load_changes.md/.json."""
    c, cal, rigs = _prepare(recipe, out, jobs)
    scenarios = _get(recipe, "scenarios", ["load_steps", "load_switch"], "str_list")
    seeds = _get(recipe, "seeds", [1, 2, 3], "int_list")
    first = next(iter(rigs))
    jl = [{"scenario": sc, "mass": None, "seed": s, "rigs": rigs, "keep_series": first if s == seeds[0] else None,
           **c} for sc in scenarios for s in seeds]
    results = run_all(run_job, jl, jobs, on_run)
    data = {"kind": "load_changes", "recipe": recipe.get("_source"), "rig_seed": c["rig_seed"],
            "calibration": cal, "rigs": {}}
    title = f"Load changes on the simulated rig ({', '.join(scenarios)}; {len(seeds)} seeds)"
    sections = []
    headers = ["Scenario", "Seed", "t change s", "kg", "Detected after s", "Re-converged after s", "False alarms"]
    for label in rigs:
        rows, trs = [], []
        for r in results:
            for ch in change_figures(r, label):
                rows.append({"scenario": r["scenario"], "seed": r["seed"], **ch})
                trs.append([r["scenario"], r["seed"], _f(ch["t_change"], ".2f"),
                            f"{ch['from_kg']:g} -> {ch['to_kg']:g}", _f(ch["delay_s"], ".3f"),
                            _f(ch["reconvergence_s"], ".2f"), ch["false_alarms_in_run"]])
        det = all(x["detected_within_1s"] for x in rows) if rows else False
        rec = all(x["reconverged_within_10s"] for x in rows) if rows else False
        delays = [x["delay_s"] for x in rows if x["delay_s"] is not None]
        recs = [x["reconvergence_s"] for x in rows if x["reconvergence_s"] is not None]
        acc = {"all_detected_within_1s": det, "all_reconverged_within_10s": rec,
               "max_delay_s": max(delays) if delays else None, "max_reconvergence_s": max(recs) if recs else None,
               "missed": sum(1 for x in rows if not x["detected_within_1s"]),
               "not_reconverged": sum(1 for x in rows if not x["reconverged_within_10s"]),
               "changes": len(rows)}
        data["rigs"][label] = {"changes": rows, "acceptance": acc}
        sections.append(Section(f"{label} rig file", tables=[table(f"Load changes, {label} rig file", headers, trs)]))
        sections.append(Section(f"Acceptance, {label} rig file", level=3, text="\n\n".join([
               f"- every change detected within 1 s: {det} (max delay {_f(acc['max_delay_s'], '.3f')} s, "
               f"{acc['missed']} of {acc['changes']} missed or late)",
               f"- re-converged within 10 s: {rec} (max {_f(acc['max_reconvergence_s'], '.2f')} s, "
               f"{acc['not_reconverged']} not)"])))
    kept = {f"{r['scenario']}, seed {r['seed']}, {first} rig file": r["series"] for r in results if "series" in r}
    figures = {"payload_estimates": figure_payload_runs(kept, "Payload estimate through the load changes")}
    captions = {"payload_estimates": "Payload estimate with its 95 % interval, the true mass, the detected load "
                                     "changes (dotted) and the re-convergence stretches (shaded), kg"}
    sections.append(Section("Estimate through the load changes", figures=["payload_estimates"]))
    data["runs"] = _strip(results)
    write_study(out, "load_changes", title, sections, data, figures, captions)
    return data


# ---------------------------------------------------------------- handling


def run_handling(recipe: dict, out: Path, jobs: int = 2, on_run=None) -> dict:
    """Set 2: error of the estimate at ``probe_time`` (40 s) and from then on; handling.md/.json."""
    c, cal, rigs = _prepare(recipe, out, jobs)
    scenario = _get(recipe, "scenario", "handling", str)
    payloads = _get(recipe, "payloads", [2.5, 5.0], "num_list")
    seeds = _get(recipe, "seeds", [1, 2, 3], "int_list")
    tp = _get(recipe, "probe_time", 40.0, float)
    pick = _get(recipe, "pick_time", 2.0, float)
    first = next(iter(rigs))
    jl = [{"scenario": scenario, "mass": m, "seed": s, "rigs": rigs, "probe_times": [tp],
           "load_schedule": [(0.0, 0.0), (pick, m)], "keep_series": first if s == seeds[0] else None, **c}
          for m in payloads for s in seeds]
    results = run_all(run_job, jl, jobs, on_run)
    data = {"kind": "handling", "recipe": recipe.get("_source"), "rig_seed": c["rig_seed"],
            "calibration": cal, "probe_time_s": tp, "rigs": {}}
    title = f"Handling (Set 2) on the simulated rig: {scenario}"
    sections = []
    headers = ["Mass kg", "Seed", f"m_hat at {tp:g} s", "Error %", f"Max error % after {tp:g} s", "Final kg"]
    for label in rigs:
        rows, trs = [], []
        for r in results:
            p = r["by_rig"][label]["probes"].get(str(tp))
            if p is None:
                raise ConfigError(f"{recipe.get('_source')}: the runs are shorter than probe_time {tp} s")
            m = r["mass"]
            e = (p["m_hat"] - m) / m * 100.0  # signed
            emax = p["max_abs_err_after"] / m * 100.0
            rows.append({"mass_kg": m, "seed": r["seed"], "m_hat_at_probe": p["m_hat"], "error_pct": e,
                         "abs_error_pct": abs(e), "max_abs_error_after_pct": emax,
                         "final_kg": r["by_rig"][label]["final_kg"]})
            trs.append([_f(m, ".1f"), r["seed"], _f(p["m_hat"]), _f(e, ".2f"), _f(emax, ".2f"),
                        _f(r["by_rig"][label]["final_kg"])])
        acc = {"within_5pct_at_probe": all(x["abs_error_pct"] <= 5.0 for x in rows),
               "within_5pct_from_probe_on": all(x["max_abs_error_after_pct"] <= 5.0 for x in rows),
               "worst_abs_error_pct": max(x["abs_error_pct"] for x in rows),
               "worst_abs_error_after_pct": max(x["max_abs_error_after_pct"] for x in rows)}
        data["rigs"][label] = {"rows": rows, "acceptance": acc}
        sections.append(Section(f"{label} rig file", tables=[table(f"Handling, {label} rig file", headers, trs)]))
        sections.append(Section(f"Acceptance, {label} rig file", level=3, text=
               f"- within 5 % at {tp:g} s: {'yes' if acc['within_5pct_at_probe'] else 'no'}, the worst run is "
               f"{acc['worst_abs_error_pct']:.2f} % off there; from then on: "
               f"{'yes' if acc['within_5pct_from_probe_on'] else 'no'}, at worst {acc['worst_abs_error_after_pct']:.2f} % "
               f"off at some sample"))
    kept = {f"{r['mass']:g} kg, seed {r['seed']}, {first} rig file": r["series"] for r in results if "series" in r}
    figures = {"payload_estimates": figure_payload_runs(kept, f"Payload estimate per payload ({scenario}, "
                                                              f"picked at {pick:g} s)")}
    captions = {"payload_estimates": f"Payload estimate with its 95 % interval and the true mass, kg, one run per "
                                     f"payload (the figures above are read at {tp:g} s)"}
    sections.append(Section("Estimate per payload", figures=["payload_estimates"]))
    data["runs"] = _strip(results)
    write_study(out, "handling", title, sections, data, figures, captions)
    return data
