"""Study output helpers: recipe values, cells, tables and the writer through the report code."""

import json

import numpy as np
import pytest

from hydrolog.errors import ConfigError
from hydrolog.report.render import Section
from hydrolog.studies.output import (figure_estimate_errors, figure_joint_errors_compare, figure_payload_runs, fmt,
                                     recipe_value, series, table, write_study)


def test_recipe_value_checks_each_kind_and_names_file_and_key():
    rec = {"_source": "r.toml", "seeds": [1, 2], "payloads": [0, 2.5], "names": ["a"], "t": 0.0, "n": True}
    assert recipe_value(rec, "seeds", None, "int_list") == [1, 2]
    assert recipe_value(rec, "payloads", None, "num_list") == [0.0, 2.5]
    assert recipe_value(rec, "missing", 3.0, float) == 3.0 and recipe_value(rec, "missing") is None
    assert recipe_value(rec, "t", None, float, zero_ok=True) == 0.0
    with pytest.raises(ConfigError, match=r"r\.toml: 't' must be a positive number, got 0\.0"):
        recipe_value(rec, "t", None, float)
    with pytest.raises(ConfigError, match=r"r\.toml: 'x' must be a number >= 0, got inf"):
        recipe_value({**rec, "x": float("inf")}, "x", None, float, zero_ok=True)
    with pytest.raises(ConfigError, match="'n' must be an integer, got True"):
        recipe_value(rec, "n", None, int)
    with pytest.raises(ConfigError, match="'names' must be a non-empty array of integers"):
        recipe_value(rec, "names", None, "int_list")
    with pytest.raises(ConfigError, match="study recipe: 'seeds' must be a string"):
        recipe_value({"seeds": [1]}, "seeds", None, str)


def test_fmt_and_table():
    assert fmt(1.23456) == "1.235" and fmt(None) == "-" and fmt(float("nan"), missing="n/a") == "n/a"
    tb = table("cap", ["a", "b"], [["1", 2], ["x", 3]], note="n")
    assert tb.caption == "cap" and tb.note == "n" and list(tb.frame.columns) == ["a", "b"]
    assert tb.frame["b"].tolist() == [2, 3]


def test_write_study_writes_md_html_json_and_pngs(tmp_path, self_contained_html):
    t = np.arange(0, 2, 0.025)
    q = np.stack([np.sin(t + k) for k in range(4)], 1)
    runs = {"C1": series(t, q=q + 0.001, qref=q), "C2": series(t, q=q - 0.0005, qref=q)}
    m = np.where(t < 1, 0.0, 2.5)
    pay = {"run": {**series(t, m_hat=m + 0.05, m_lo=m - 0.1, m_hi=m + 0.2, m_true=m), "events": [1.2],
                   "segments": [{"t_start_s": 0.0, "t_end_s": 1.0, "convergence_s": 0.1},
                                {"t_start_s": 1.0, "t_end_s": 2.0, "convergence_s": 0.5}]}}
    figs = {"errors": figure_joint_errors_compare(runs, "e"),
            "estimates": figure_estimate_errors({"a": (np.array([0.0, 5.0]), np.array([0.02, 5.1]))}, "m"),
            "payload": figure_payload_runs(pay, "p")}
    files = write_study(tmp_path, "demo", "Demo study", [Section("Part", text="hello", tables=[
        table("T", ["Mass kg", "Seed"], [["5.0", 1]])], figures=list(figs))], {"kind": "demo", "x": float("nan")},
        figs, {"errors": "tracking errors"})
    assert files.markdown.name == "demo.md" and files.html.name == "demo.html" and files.summary.name == "demo.json"
    assert json.loads(files.summary.read_text()) == {"kind": "demo", "x": None}
    md = files.markdown.read_text()
    assert md.startswith("# Demo study") and "| Mass kg | Seed |" in md and "![tracking errors](errors.png)" in md
    page = self_contained_html(files.html)
    assert page.count("data:image/png;base64,") == 3 and "<td>5.0</td><td>1</td>" in page
    assert sorted(p.name for p in tmp_path.glob("*.png")) == ["errors.png", "estimates.png", "payload.png"]
    ax = figs["errors"].axes[0]
    np.testing.assert_allclose(ax.lines[0].get_ydata(), np.rad2deg(0.001), rtol=1e-9)
    assert [x.get_text() for x in ax.get_legend().get_texts()] == ["C1", "C2"]
    pax = figs["payload"].axes[0]
    assert sum(1 for ln in pax.lines if ln.get_linestyle() == ":") == 1  # the event
