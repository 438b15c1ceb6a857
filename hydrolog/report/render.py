"""Report writers: markdown, a self-contained HTML page, JSON; every file written atomically.

:func:`write_report` is the one entry point that ``hydrolog report``, ``hydrolog batch`` and the
studies (``hydrolog study``) call::

    write_report(out_dir, "Table 3 study",
                 sections=[Section("Estimation", text="...", tables=[Table("Table 3", frame)],
                                   figures=["payload"])],
                 figures={"payload": fig_or_png_bytes},
                 summary={...})

It writes ``report.md``, ``report.html`` (images embedded as base64 ``data:`` URIs, inline CSS,
no link to anything outside the page), ``summary.json`` and one PNG per figure.  Each file is
written through :mod:`hydrolog.io.atomic` (temporary name, fsync, rename), and ``summary.json`` comes last,
so a report killed half-way never leaves a half-written file.
"""

from __future__ import annotations

import base64
import html
import json
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pandas as pd

from hydrolog.errors import LogWriteError
from hydrolog.io.atomic import write_bytes_atomic, write_text_atomic  # every file of a report (io/atomic.py)


@dataclass(frozen=True)
class Table:
    """A captioned table; ``frame``'s columns are the header (units in the names)."""

    caption: str
    frame: pd.DataFrame
    note: str = ""


@dataclass(frozen=True)
class Section:
    """A report section: a heading, paragraphs of text, tables, and figure names (keys of ``figures``)."""

    heading: str
    text: str = ""
    tables: Sequence[Table] = ()
    figures: Sequence[str] = ()
    level: int = 2


@dataclass(frozen=True)
class ReportFiles:
    """Paths written by :func:`write_report`."""

    markdown: Path
    html: Path
    summary: Path
    pngs: Mapping[str, Path] = field(default_factory=dict)


# ------------------------------------------------------------------ JSON

def jsonable(obj: Any) -> Any:
    """JSON-safe copy: NaN/inf -> None, numpy -> Python, tuples -> lists, DataFrames -> records."""
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, pd.DataFrame):
        return jsonable(obj.to_dict(orient="records"))
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def dumps_json(obj: Any) -> str:
    return json.dumps(jsonable(obj), indent=2, allow_nan=False) + "\n"


# ------------------------------------------------------------------ cells and tables


def format_cell(v: Any) -> str:
    """A table cell: numbers to 4 significant digits, missing values as an en dash."""
    if v is None:
        return "–"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        v = float(v)
        if not math.isfinite(v):
            return "–" if math.isnan(v) else ("∞" if v > 0 else "-∞")
        return f"{v:.4g}"
    return str(v)


def markdown_table(frame: pd.DataFrame) -> str:
    """A GitHub pipe table of ``frame`` (index dropped; put labels in a column)."""
    esc = lambda s: " ".join(str(s).splitlines()).replace("|", "\\|")  # noqa: E731
    head = "| " + " | ".join(esc(c) for c in frame.columns) + " |"
    rule = "|" + "|".join("---" for _ in frame.columns) + "|"
    rows = ["| " + " | ".join(esc(format_cell(v)) for v in row) + " |"
            for row in frame.itertuples(index=False, name=None)]
    return "\n".join([head, rule, *rows])


def html_table(frame: pd.DataFrame, caption: str = "") -> str:
    e = html.escape
    parts = ["<table>"]
    if caption:
        parts.append(f"<caption>{e(caption)}</caption>")
    parts.append("<thead><tr>" + "".join(f"<th>{e(str(c))}</th>" for c in frame.columns) + "</tr></thead>")
    parts.append("<tbody>")
    for row in frame.itertuples(index=False, name=None):
        parts.append("<tr>" + "".join(f"<td>{e(format_cell(v))}</td>" for v in row) + "</tr>")
    parts.append("</tbody></table>")
    return "\n".join(parts)


# ------------------------------------------------------------------ documents


_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 2em auto; max-width: 1100px;
       color: #222; line-height: 1.45; padding: 0 1em; }
h1 { border-bottom: 2px solid #345; padding-bottom: .2em; }
h2 { border-bottom: 1px solid #bbb; margin-top: 2em; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }
caption { caption-side: top; text-align: left; font-weight: bold; padding: .3em 0; }
th, td { border: 1px solid #ccc; padding: .25em .6em; text-align: right; }
th { background: #eef2f6; }
td:first-child, th:first-child { text-align: left; }
figure { margin: 1.5em 0; }
figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: .9em; color: #555; }
p.note { font-size: .85em; color: #555; }
""".strip()


def _png_bytes(fig_or_bytes) -> bytes:
    if isinstance(fig_or_bytes, (bytes, bytearray)):
        return bytes(fig_or_bytes)
    from hydrolog.report.plots import figure_png

    return figure_png(fig_or_bytes)


def _safe_stem(name: str) -> str:
    stem = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._")
    return stem or "figure"


def _paragraphs(text: str) -> list[str]:
    return [p.strip() for p in re.split(r"\n\s*\n", text or "") if p.strip()]


def render_markdown(title: str, sections: Sequence[Section], png_names: Mapping[str, str],
                    captions: Mapping[str, str]) -> str:
    out = [f"# {title}", ""]
    for s in sections:
        out += ["#" * max(2, s.level) + f" {s.heading}", ""]
        for p in _paragraphs(s.text):
            out += [p, ""]
        for tb in s.tables:
            out += [f"**{tb.caption}**", "", markdown_table(tb.frame), ""]
            if tb.note:
                out += [f"_{tb.note}_", ""]
        for name in s.figures:
            if name in png_names:
                out += [f"![{captions.get(name, name)}]({png_names[name]})", ""]
    return "\n".join(out).rstrip() + "\n"


def render_html(title: str, sections: Sequence[Section], pngs: Mapping[str, bytes],
                captions: Mapping[str, str]) -> str:
    """A self-contained page: inline CSS, images as data URIs, no external reference."""
    e = html.escape
    body = [f"<h1>{e(title)}</h1>"]
    for s in sections:
        lv = min(6, max(2, s.level))
        body.append(f"<h{lv}>{e(s.heading)}</h{lv}>")
        for p in _paragraphs(s.text):
            body.append(f"<p>{e(p)}</p>")
        for tb in s.tables:
            body.append(html_table(tb.frame, tb.caption))
            if tb.note:
                body.append(f'<p class="note">{e(tb.note)}</p>')
        for name in s.figures:
            if name in pngs:
                b64 = base64.b64encode(pngs[name]).decode("ascii")
                cap = e(captions.get(name, name))
                body.append(f'<figure><img alt="{cap}" src="data:image/png;base64,{b64}">'
                            f"<figcaption>{cap}</figcaption></figure>")
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>{e(title)}</title>\n<style>\n{_CSS}\n</style>\n</head>\n<body>\n"
            + "\n".join(body) + "\n</body>\n</html>\n")


def write_report(out_dir, title: str, sections: Sequence[Section] = (),
                 figures: Mapping[str, Any] | None = None, summary: Mapping[str, Any] | None = None,
                 captions: Mapping[str, str] | None = None, basename: str = "report",
                 summary_name: str = "summary.json") -> ReportFiles:
    """Write a report folder: ``report.md``, ``report.html``, ``summary.json`` and ``<figure>.png``.

    Parameters
    ----------
    out_dir : folder (created if missing)
    title : the report's title
    sections : :class:`Section` list, in order; a section's ``figures`` name keys of ``figures``
    figures : name -> matplotlib Figure or PNG bytes; figures no section names are appended
        in a last "Figures" section
    summary : JSON-able mapping written to ``summary.json`` (NaN -> null)
    captions : name -> caption of the figure (defaults to the name)
    basename : stem of the markdown and HTML files (a study may write ``table3.md``/``.html``)
    summary_name : file name of the JSON summary (``table3.json``)

    Returns
    -------
    ReportFiles
    """
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise LogWriteError(f"{out}: {err}") from err
    figures = dict(figures or {})
    captions = dict(captions or {})
    pngs = {name: _png_bytes(f) for name, f in figures.items()}
    names, paths = {}, {}
    for name, data in pngs.items():
        fname = _safe_stem(name) + ".png"
        names[name] = fname
        paths[name] = write_bytes_atomic(out / fname, data)
    placed = {n for s in sections for n in s.figures}
    left = [n for n in figures if n not in placed]
    secs = list(sections) + ([Section("Figures", figures=left)] if left else [])
    md = write_text_atomic(out / f"{basename}.md", render_markdown(title, secs, names, captions))
    ht = write_text_atomic(out / f"{basename}.html", render_html(title, secs, pngs, captions))
    sj = write_text_atomic(out / summary_name, dumps_json(summary or {}))
    return ReportFiles(md, ht, sj, paths)


# ------------------------------------------------------------------ a report of runs (hydrolog report)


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
    from hydrolog.report.plots import trace_figures, transitions_from_segments, unsettled_from_segments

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
    """``hydrolog report``: estimate and replay each log (traces are taken as they are), then
    write one report of every run (overview, Tables 2 and 3 forms, plots) to ``out_dir``.

    ``inputs`` are files, folders or glob patterns (:func:`hydrolog.batch.expand_inputs`):
    what is no log at all (``.meta.json`` sidecars, scripts) is skipped and listed."""
    from hydrolog.report.summary import summarize_path
    from hydrolog.rig import load_rig

    from hydrolog.batch import expand_inputs

    rig_obj = load_rig(rig) if isinstance(rig, (str, os.PathLike)) else rig
    skipped: list = []
    paths = expand_inputs(inputs, skipped=skipped)
    runs = [summarize_path(p, rig_obj, controller=controller, channel_map=channel_map) for p in paths]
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
            prefix = _safe_stem(s.name) + "_"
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
