"""Report writers: markdown, self-contained HTML, JSON, all atomic."""

import base64
import json
import os
import re

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings, strategies as st
from matplotlib.figure import Figure

from hydrolog.errors import LogWriteError
from hydrolog.report import render
from hydrolog.report.render import Section, Table, write_report


def _fig(title):
    fig = Figure(figsize=(4, 3))
    ax = fig.subplots()
    ax.plot([0, 1, 2], [0, 1, 0])
    ax.set_title(title)
    return fig


@pytest.fixture
def report(tmp_path):
    tab = pd.DataFrame({"joint": [1, 2], "max_error_deg": [0.12345678, np.nan], "note": ["a|b", None]})
    sections = [Section("Tracking", text="First paragraph.\n\nSecond <b>not bold</b>.",
                        tables=[Table("Table 2: tracking", tab, note="e = q - qref")], figures=["joint_errors"])]
    figs = {"joint_errors": _fig("Joint errors"), "payload": _fig("Payload")}
    files = write_report(tmp_path / "out", "Run <1>", sections, figs,
                         summary={"mass_kg": 5.0, "nan": float("nan"), "arr": np.arange(3)},
                         captions={"payload": "Payload estimate"})
    return tmp_path / "out", files


def test_every_file_is_written_and_pngs_are_real(report):
    out, files = report
    assert sorted(p.name for p in out.iterdir()) == ["joint_errors.png", "payload.png", "report.html",
                                                    "report.md", "summary.json"]
    for p in files.pngs.values():
        assert p.read_bytes()[:4] == b"\x89PNG" and p.stat().st_size > 1000


def test_html_is_self_contained(report):
    out, files = report
    page = files.html.read_text()
    imgs = re.findall(r'<img [^>]*src="([^"]+)"', page)
    assert len(imgs) == 2 and all(s.startswith("data:image/png;base64,") for s in imgs)
    for s in imgs:  # the embedded bytes are the PNG files
        data = base64.b64decode(s.split(",", 1)[1])
        assert data in {p.read_bytes() for p in files.pngs.values()}
    assert not re.search(r"https?://|<link|<script|url\(|href=|@import", page, re.I)
    assert "<style>" in page
    assert "Second &lt;b&gt;not bold&lt;/b&gt;." in page  # text is escaped, not markup
    assert "<title>Run &lt;1&gt;</title>" in page


def test_markdown_has_table_figures_and_unplaced_figures_section(report):
    out, files = report
    md = files.markdown.read_text()
    assert md.startswith("# Run <1>\n")
    assert "| joint | max_error_deg | note |" in md
    assert "| 1 | 0.1235 | a\\|b |" in md and "| 2 | – | – |" in md
    assert "![joint_errors](joint_errors.png)" in md
    assert "## Figures" in md and "![Payload estimate](payload.png)" in md


def test_summary_json_is_strict_json(report):
    out, files = report
    data = json.loads(files.summary.read_text())
    assert data == {"mass_kg": 5.0, "nan": None, "arr": [0, 1, 2]}


def test_write_report_into_unwritable_place_raises(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(LogWriteError, match="file"):
        write_report(blocker / "sub", "t")


def test_atomic_write_leaves_old_file_when_writing_fails(tmp_path, monkeypatch):
    target = tmp_path / "summary.json"
    target.write_text("old")

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(LogWriteError, match="disk full"):
        render.write_text_atomic(target, "new")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]  # no temporary left


@settings(max_examples=50, deadline=None)
@given(st.lists(st.one_of(st.floats(allow_nan=True), st.none(), st.integers(-10**6, 10**6),
                          st.text(max_size=5)), min_size=1, max_size=6))
def test_markdown_table_has_one_cell_per_value(values):
    frame = pd.DataFrame({"v": values}, dtype=object)
    lines = render.markdown_table(frame).splitlines()
    assert len(lines) == 2 + len(values)
    for ln in lines[2:]:
        assert len(re.findall(r"(?<!\\)\|", ln)) == 2


@settings(max_examples=50, deadline=None)
@given(st.recursive(st.one_of(st.floats(), st.integers(), st.none(), st.text(max_size=3)),
                    lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=3), c, max_size=3),
                    max_leaves=10))
def test_dumps_json_always_gives_strict_json(obj):
    json.loads(render.dumps_json(obj))  # allow_nan=False inside: NaN/inf must have become null


def test_a_study_can_name_its_files(tmp_path):
    tab = pd.DataFrame({"Mass kg": [0.0, 2.5], "Avg. kg": [0.1, 2.6]})
    files = write_report(tmp_path, "Table 3", [Section("Nominal rig", tables=[Table("Table 3", tab)])],
                         summary={"rows": 2}, basename="table3", summary_name="table3.json")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table3.html", "table3.json", "table3.md"]
    assert "| 2.5 | 2.6 |" in files.markdown.read_text()
    assert "<td>2.6</td>" in files.html.read_text()
