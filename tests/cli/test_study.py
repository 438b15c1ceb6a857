"""`hydrolog study`: a tiny Table 3 and load-change study end to end (markdown, self-contained HTML,
JSON, figures); recipe errors."""

import json

import pytest
from click.testing import CliRunner

from hydrolog.cli.main import cli
from hydrolog.studies.estimation import table3_acceptance, table3_rows


def test_tiny_table3_study_writes_markdown_html_and_json(tmp_path, self_contained_html):
    recipe = tmp_path / "tiny.toml"
    recipe.write_text('kind = "table3"\nscenario = "paper_p2p"\npayloads = [0.0, 5.0]\nseeds = [1]\n'
                      'duration = 4.0\ncalibration_duration = 7.0\ncalibration_seed = 100\n')
    out = tmp_path / "out"
    r = CliRunner().invoke(cli, ["study", str(recipe), "-o", str(out), "-j", "2", "--json"])
    assert r.exit_code == 0, r.output
    acc = json.loads(r.output)["acceptance"]
    assert set(acc) == {"calibrated", "nominal"}
    data = json.loads((out / "table3.json").read_text())
    rows = data["rigs"]["calibrated"]["rows"]
    assert [row["mass_kg"] for row in rows] == [0.0, 5.0] and all(row["runs"] == 1 for row in rows)
    md = (out / "table3.md").read_text()
    assert "| Mass kg | Avg. kg |" in md and "## nominal rig file" in md
    assert "(estimate_vs_truth.png)" in md and (out / "estimate_vs_truth.png").stat().st_size > 1000
    page = self_contained_html(out / "table3.html")
    assert "<th>Mass kg</th><th>Avg. kg</th>" in page and "nominal rig file" in page
    assert (out / "calibrated_rig.toml").read_text().startswith("# Calibrated by the study runner")
    loaded = [row for row in rows if row["mass_kg"] == 5.0][0]
    if "avg_kg" in loaded:
        assert abs(loaded["avg_kg"] - 5.0) < 1.0


def test_tiny_load_change_study_plots_the_estimate_with_its_event(tmp_path, self_contained_html):
    recipe = tmp_path / "lc.toml"
    recipe.write_text('kind = "load_changes"\nscenarios = ["load_steps"]\nseeds = [1]\nduration = 64.0\n'
                      'calibration_duration = 7.0\n')
    out = tmp_path / "out"
    r = CliRunner().invoke(cli, ["study", str(recipe), "-o", str(out), "-j", "2"])
    assert r.exit_code == 0, r.output
    assert f"wrote {out / 'load_changes.md'}, {out / 'load_changes.html'} and {out / 'load_changes.json'}" in r.output
    data = json.loads((out / "load_changes.json").read_text())
    changes = data["rigs"]["calibrated"]["changes"]
    assert [c["t_change"] for c in changes] == [61.0] and changes[0]["to_kg"] == 2.5
    assert all("series" not in run for run in data["runs"])  # the figure's arrays stay out of the JSON
    md = (out / "load_changes.md").read_text()
    assert "| load_steps | 1 | 61.00 | 0 -> 2.5 |" in md and "(payload_estimates.png)" in md
    assert (out / "payload_estimates.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    self_contained_html(out / "load_changes.html")


def _run(mass, m_hat, covered):
    seg = {"convergence_s": 1.0, "settled": True}
    return {"mass": mass, "by_rig": {"x": {"segments": [seg], "settled": [{"m_hat": m_hat, "covered": covered}],
                                           "final_kg": m_hat[-1]}}}


def test_table3_aggregation_and_acceptance():
    runs = [_run(5.0, [5.0, 5.1], 2), _run(5.0, [4.9, 4.7], 1), _run(0.0, [0.05, 0.0], 2)]
    rows = table3_rows(runs, "x", [0.0, 5.0])
    five = rows[1]
    assert five["avg_kg"] == pytest.approx((5.05 + 4.8) / 2) and five["max_kg"] == 5.1 and five["min_kg"] == 4.7
    assert five["worst_run_error_pct"] == pytest.approx(-4.0) and five["worst_run_abs_error_pct"] == pytest.approx(4.0)
    assert five["coverage"] == pytest.approx(0.75)
    acc = table3_acceptance(rows)
    assert acc["avg_error_le_2pct"] and acc["no_run_off_by_gt_5pct"] and acc["empty_within_0p1kg"]
    assert acc["coverage"] == pytest.approx(5 / 6) and not acc["coverage_ge_90pct"]
    never = _run(0.0, [0.3], 0)
    never["by_rig"]["x"]["settled"] = [None]
    acc = table3_acceptance(table3_rows(runs + [never], "x", [0.0, 5.0]))
    assert not acc["empty_within_0p1kg"] and acc["never_settled_runs"] == 1 and not acc["convergence_le_10s"]


def test_unknown_kind_is_an_error(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('kind = "nope"\n')
    r = CliRunner().invoke(cli, ["study", str(p), "-o", str(tmp_path / "o")])
    assert r.exit_code == 1 and "'kind' must be one of" in r.output


def test_bad_recipe_value_names_the_key(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('kind = "table3"\npayloads = "five"\n')
    r = CliRunner().invoke(cli, ["study", str(p), "-o", str(tmp_path / "o")])
    assert r.exit_code == 1 and "'payloads' must be a non-empty array" in r.output


def test_study_shows_one_plain_line_per_run_off_a_terminal(tmp_path):
    recipe = tmp_path / "tiny.toml"
    recipe.write_text('kind = "table3"\nscenario = "paper_p2p"\npayloads = [0.0, 5.0]\nseeds = [1]\n'
                      'duration = 3.0\ncalibration_duration = 7.0\ncalibration_seed = 100\n')
    r = CliRunner().invoke(cli, ["study", str(recipe), "-o", str(tmp_path / "out"), "-j", "1"])
    assert r.exit_code == 0, r.output
    lines = [ln for ln in r.output.splitlines() if ln.startswith("[")]
    assert lines[0].startswith("[1/2] run done: ") and "mass 0" in lines[0] and lines[1].startswith("[2/2] run done:")
    assert all("\r" not in ln and "\x1b" not in ln for ln in lines)
