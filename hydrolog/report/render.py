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


def safe_stem(name: str) -> str:
    """``name`` as a file stem: runs of other characters than letters, digits, ``_.-`` become ``_``."""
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
        fname = safe_stem(name) + ".png"
        names[name] = fname
        paths[name] = write_bytes_atomic(out / fname, data)
    placed = {n for s in sections for n in s.figures}
    left = [n for n in figures if n not in placed]
    secs = list(sections) + ([Section("Figures", figures=left)] if left else [])
    md = write_text_atomic(out / f"{basename}.md", render_markdown(title, secs, names, captions))
    ht = write_text_atomic(out / f"{basename}.html", render_html(title, secs, pngs, captions))
    sj = write_text_atomic(out / summary_name, dumps_json(summary or {}))
    return ReportFiles(md, ht, sj, paths)
