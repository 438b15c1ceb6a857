"""The report of runs that ``hydrolog report`` writes: an overview, per run the notes, the
tracking and estimation tables in the forms of the paper's Tables 2 and 3, and every plot the
trace allows.

The runs come from the pipeline (:func:`hydrolog.pipeline.summarize_inputs`: each log
estimated and replayed, each trace taken as it is); this module only lays them out and writes
them with :func:`hydrolog.report.render.write_report`.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import pandas as pd

from hydrolog.pipeline import resolve_rig, summarize_inputs
from hydrolog.report.plots import trace_figures, transitions_from_segments, unsettled_from_segments
from hydrolog.report.render import ReportFiles, Section, Table, format_cell, safe_stem, write_report

#: excitation below this: the data could not tell the payload from the other parameters
LOW_EXCITATION = 0.1

_CAPTIONS = {
    "joint_errors": "Joint tracking error e = q - q_ref per joint, deg (paper Fig. 6 / 10)",
    "load_point_error": "Load-point position error in x, y, z, cm (paper Fig. 11)",
    "payload": "Payload estimate with its 95 % interval, true mass, detected load changes and "
               "shaded transitions, kg (paper Fig. 8 / 12)",
    "parameters": "All parameter estimates (paper Fig. 7)",
    "pressures": "Chamber pressures, bar",
    "valve_commands": "Valve commands, recorded and replayed, V",
    "excitation": "Excitation of the payload parameter over time",
}


def table2(summary, controller: str | None = None) -> pd.DataFrame:
    """Tracking per joint in the form of the paper's Table 2 (deg, deg s)."""
    tr = summary.tracking
    if tr is None or len(tr) == 0:
        return pd.DataFrame()
    out = pd.DataFrame({
        "Controller": controller or "",
        "Angle": [f"Joint-{int(j)}" for j in tr["joint"]],
        "Max error (deg)": tr["max_error_deg"].to_numpy(float),
        "RMSE (deg)": tr["rmse_deg"].to_numpy(float),
        "IAE (deg s)": tr["iae_deg_s"].to_numpy(float),
    })
    if "p95_deg" in tr.columns:
        out["95 % of |e| below (deg)"] = tr["p95_deg"].to_numpy(float)
    return out


def cartesian_table(summary) -> pd.DataFrame:
    c = summary.cartesian
    if c is None or len(c) == 0:
        return pd.DataFrame()
    r = c.iloc[0]
    return pd.DataFrame([{"Signal": "load point |p - p_ref|",
                          "Max error (cm)": r.get("max_error_cm"), "RMSE (cm)": r.get("rmse_cm"),
                          "IAE (cm s)": r.get("iae_cm_s"), "95 % below (cm)": r.get("p95_cm")}])


def command_table(extra) -> pd.DataFrame:
    """Per joint max |u_cmd - u| and RMS, V, from the replay's command figures (trace metadata)."""
    rep = (extra or {}).get("replay")
    cmd = rep.get("command") if isinstance(rep, Mapping) else None
    if not cmd:
        return pd.DataFrame()
    mx, rms = list(cmd.get("max_diff_v") or []), list(cmd.get("rms_diff_v") or [])
    return pd.DataFrame({"Controller replayed": rep.get("controller", ""),
                         "Angle": [f"Joint-{i + 1}" for i in range(len(mx))],
                         "Max |u_cmd - u| (V)": mx, "RMS (V)": rms})


def table3(summary) -> pd.DataFrame:
    """Estimation per constant-load segment in the form of the paper's Table 3 (kg, %, s)."""
    segs = list((summary.estimate or {}).get("segments") or [])
    rows = []
    for s in segs:
        st = s.get("settled_stats") or {}
        errs = [st.get("error_avg_pct"), st.get("error_max_pct"), st.get("error_min_pct")]
        err = "/".join("–" if e is None else f"{e:+.1f}" for e in errs) if st else "–"
        rows.append({
            "Segment (s)": f"{s['t_start_s']:.1f}–{s['t_end_s']:.1f}",
            "Mass kg": s.get("true_mass_kg"),
            "Avg. kg": st.get("avg_kg"), "Max. kg": st.get("max_kg"), "Min. kg": st.get("min_kg"),
            "RMSE kg": st.get("rmse_kg"), "SD kg": st.get("sd_kg"),
            "Error (%) Avg./Max./Min.": err,
            "Final kg": s.get("mass_kg"),
            "Convergence (s)": s.get("convergence_s") if s.get("convergence_s") is not None else "never settled",
        })
    return pd.DataFrame(rows)


_OVERVIEW = (("name", "Run"), ("kind", "Input"), ("duration_s", "Duration (s)"), ("mass_kg", "Payload (kg)"),
             ("ci95_lo_kg", "95 % low (kg)"), ("ci95_hi_kg", "95 % high (kg)"), ("true_mass_kg", "True (kg)"),
             ("error_pct", "Worst segment error (%, signed)"), ("convergence_s", "Worst convergence (s)"),
             ("excitation", "Excitation"), ("verdict", "Verdict"),
             ("n_events", "Load changes"), ("max_error_deg", "Max joint error (deg)"),
             ("cart_max_error_cm", "Max load-point error (cm)"))


def overview_table(summaries) -> pd.DataFrame:
    rows = []
    for s in summaries:
        r = s.row()
        row = {label: r.get(k) for k, label in _OVERVIEW}
        if r.get("convergence_s") is None and r.get("n_segments"):
            row["Worst convergence (s)"] = "never settled"
        rows.append(row)
    return pd.DataFrame(rows)


def _run_notes(summary, extra=None) -> str:
    r = summary.row()
    est = summary.estimate or {}
    notes = []
    if r.get("mass_kg") is not None:
        lo, hi = r.get("ci95_lo_kg"), r.get("ci95_hi_kg")
        notes.append(f"Final payload estimate {r['mass_kg']:.3f} kg (95 % interval {format_cell(lo)} to "
                     f"{format_cell(hi)} kg)" + (f"; true mass {r['true_mass_kg']:.3f} kg."
                                                  if r.get("true_mass_kg") is not None else "."))
    if est.get("verdict"):
        notes.append(f"Verdict: {est['verdict']} (docs/verdicts.md)."
                     + "".join(f"\n\n- Warning: {w}" for w in est.get("warnings") or []))
    exc = r.get("excitation")
    if exc is not None and exc < LOW_EXCITATION and not est.get("verdict"):
        notes.append(f"Warning: the payload was poorly excited (excitation {exc:.3g} < {LOW_EXCITATION}): "
                     "the motion did not separate the payload from the other estimated parameters "
                     "(e.g. a constant torque offset), so the estimate can wander; see the excitation plot.")
    if r.get("unsettled_segments"):
        notes.append(f"{r['unsettled_segments']} segment(s) never settled within max(5 %, 0.1 kg).")
    evs = est.get("events") or []
    if evs:
        notes.append("Load changes detected at " + ", ".join(f"{float(e['t']):.2f} s" for e in evs if "t" in e) + ".")
    if r.get("ucmd_max_diff_v") is not None:
        rep = (extra or {}).get("replay") or {}
        who = f" ({rep['controller']})" if isinstance(rep, Mapping) and rep.get("controller") else ""
        notes.append(f"Replayed controller{who} commands differ from the recorded ones by at most "
                     f"{r['ucmd_max_diff_v']:.3g} V.")
    return "\n\n".join(notes)


def run_sections(summary, trace, rig, prefix: str = "", level: int = 2):
    """Sections and figures of one run: notes, Table 2 and 3 forms, every plot the trace allows."""
    segs = list((summary.estimate or {}).get("segments") or [])
    figs = trace_figures(trace, rig, transitions=transitions_from_segments(segs),
                         excitation_threshold=LOW_EXCITATION,
                         unsettled=unsettled_from_segments(segs)) if trace is not None else {}
    named = {f"{prefix}{k}": v for k, v in figs.items()}
    caps = {f"{prefix}{k}": _CAPTIONS.get(k, k) for k in figs}
    controller = (trace.meta.extra or {}).get("controller") if trace is not None else None
    tables = []
    t2 = table2(summary, controller)
    if len(t2):
        tables.append(Table("Tracking per joint (form of Table 2)", t2,
                            note="e = q - q_ref; IAE = trapezoid integral of |e| dt."))
    tc = cartesian_table(summary)
    if len(tc):
        tables.append(Table("Load-point tracking", tc))
    tv = command_table(trace.meta.extra if trace is not None else {})
    if len(tv):
        tables.append(Table("Replayed commands against the recorded ones", tv,
                            note="u_cmd - u per joint over samples where both are finite."))
    t3 = table3(summary)
    if len(t3):
        tables.append(Table("Payload estimation per constant-load segment (form of Table 3)", t3,
                            note="Convergence: first time after the segment's start from which "
                                 "|m_hat - m| <= max(5 % of m, 0.1 kg) holds to its end; statistics over "
                                 "the settled part."))
    extra = trace.meta.extra if trace is not None else {}
    sec = Section(f"Run {summary.name}", text=f"Source: {summary.source} ({summary.kind}).\n\n"
                  + _run_notes(summary, extra), tables=tables, figures=list(named), level=level)
    return sec, named, caps


def report_runs(inputs: Sequence, out_dir, rig="lab4dof", controller: str | None = None,
                channel_map=None, title: str | None = None) -> ReportFiles:
    """``hydrolog report``: each log estimated and replayed by the pipeline (traces taken as
    they are: :func:`hydrolog.pipeline.summarize_inputs`), then one report of every run
    (overview, Tables 2 and 3 forms, plots) written to ``out_dir``.

    ``inputs`` are files, folders or glob patterns (:func:`hydrolog.io.inputs.expand_inputs`):
    what is no log at all (``.meta.json`` sidecars, scripts) is skipped and listed."""
    rig_obj = resolve_rig(rig)
    runs, skipped = summarize_inputs(inputs, rig_obj, controller=controller, channel_map=channel_map)
    summaries = [s for s, _ in runs]
    sections = []
    note = "\n\n".join(f"Skipped {p}: {why}." for p, why in skipped)
    if len(runs) > 1 or skipped:
        sections.append(Section("Overview", text=note, tables=[Table("Runs", overview_table(summaries))]))
    figures, captions = {}, {}
    used = set()
    for s, tr in runs:
        prefix = ""
        if len(runs) > 1:
            prefix = safe_stem(s.name) + "_"
            while prefix in used:
                prefix = "_" + prefix
            used.add(prefix)
        sec, figs, caps = run_sections(s, tr, rig_obj, prefix)
        sections.append(sec)
        figures.update(figs)
        captions.update(caps)
    title = title or ("hydrolog report: " + ", ".join(s.name for s in summaries))
    summary = {"title": title, "rig": getattr(rig_obj, "name", str(rig)),
               "rows": [s.row() for s in summaries], "runs": [s.to_dict() for s in summaries],
               "skipped": [{"path": p, "reason": r} for p, r in skipped]}
    return write_report(out_dir, title, sections, figures, summary, captions)
