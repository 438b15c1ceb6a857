"""`hydrolog report`: every file from a log and from a trace; HTML self-contained; PNGs real."""

import base64
import json
import re

import matplotlib.image as mpimg
import numpy as np
import pytest
from click.testing import CliRunner

from hydrolog.cli.main import cli

FIGURES = {"joint_errors", "load_point_error", "payload", "parameters", "pressures", "valve_commands",
           "excitation"}


@pytest.fixture(scope="module")
def log_path(tmp_path_factory):
    """A 6 s run with a load change at 3 s (PID)."""
    from hydrolog.io import write_log
    from hydrolog.sim import load_scenario, simulate

    d = tmp_path_factory.mktemp("report")
    log = simulate(load_scenario("paper_p2p"), controller="pid", load_schedule="0:0,3:2.5", duration=6.0, seed=4)
    write_log(log, d / "change.csv")
    return d / "change.csv"


@pytest.fixture(scope="module")
def report_dir(log_path, tmp_path_factory):
    out = tmp_path_factory.mktemp("out")
    res = CliRunner().invoke(cli, ["report", str(log_path), "-o", str(out)])
    assert res.exit_code == 0, res.output
    return out


def test_report_writes_every_file(report_dir):
    names = {p.name for p in report_dir.iterdir()}
    assert {"report.md", "report.html", "summary.json"} <= names
    assert {n[:-4] for n in names if n.endswith(".png")} == FIGURES
    for n in FIGURES:
        img = mpimg.imread(report_dir / f"{n}.png")
        assert img.shape[0] > 200 and np.std(img[..., :3]) > 0.01, n


def test_html_embeds_every_png_and_links_nothing(report_dir):
    page = (report_dir / "report.html").read_text()
    srcs = re.findall(r'src="([^"]+)"', page)
    assert len(srcs) == len(FIGURES) and all(s.startswith("data:image/png;base64,") for s in srcs)
    pngs = {(report_dir / f"{n}.png").read_bytes() for n in FIGURES}
    assert {base64.b64decode(s.split(",", 1)[1]) for s in srcs} == pngs
    assert not re.search(r"https?:|href=|<link|<script|@import|url\(", page, re.I)


def test_report_tables_follow_the_paper(report_dir):
    md = (report_dir / "report.md").read_text()
    assert "| Controller | Angle | Max error (deg) | RMSE (deg) | IAE (deg s) |" in md
    assert md.count("| pid | Joint-") == 8  # Table 2 and the replayed-commands table
    assert "Table 3" in md and "| Mass kg | Avg. kg | Max. kg | Min. kg | RMSE kg | SD kg |" in md
    rows = [ln for ln in md.splitlines() if re.match(r"\| \d+\.\d–\d+\.\d \|", ln)]
    assert len(rows) == 2  # two constant-load segments: 0 kg, then 2.5 kg
    # the log was recorded with PID and is replayed with PID: the commands come back
    cmd = [ln for ln in md.splitlines() if ln.startswith("| pid | Joint-") and ln.count("|") == 5]
    assert len(cmd) == 4 and all(float(ln.split("|")[3]) < 1e-9 for ln in cmd)


def test_summary_json_holds_the_row_and_the_estimate(report_dir):
    data = json.loads((report_dir / "summary.json").read_text())
    (row,) = data["rows"]
    assert row["name"] == "change" and row["kind"] == "log" and row["true_mass_kg"] == 2.5
    run = data["runs"][0]
    assert len(run["estimate"]["segments"]) == 2 and len(run["tracking"]) == 4


def test_report_from_a_trace_gives_the_same_rows(log_path, tmp_path):
    from hydrolog.estimation import estimate_log
    from hydrolog.io import read_log, write_log
    from hydrolog.rig import load_rig

    trace = estimate_log(read_log(log_path), load_rig("lab4dof")).to_trace()
    write_log(trace, tmp_path / "change_trace.csv")
    res = CliRunner().invoke(cli, ["report", str(tmp_path / "change_trace.csv"), str(log_path),
                                   "-o", str(tmp_path / "both"), "--json"])
    assert res.exit_code == 0, res.output
    rows = json.loads(res.output)
    assert [r["kind"] for r in rows] == ["trace", "log"]
    for k in ("mass_kg", "error_pct", "convergence_s", "max_error_deg", "cart_max_error_cm"):
        assert rows[0][k] == pytest.approx(rows[1][k], rel=1e-9, abs=1e-12), k
    md = (tmp_path / "both" / "report.md").read_text()
    assert "## Overview" in md and "change_trace_payload.png" in md and "change_payload.png" in md


def test_report_of_a_bad_log_is_one_error_line(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,q1\n0,1\n1,2\n")
    res = CliRunner().invoke(cli, ["report", str(bad), "-o", str(tmp_path / "o")])
    assert res.exit_code == 1 and res.output.startswith("Error:") and "bad.csv" in res.output
    assert "Traceback" not in res.output
