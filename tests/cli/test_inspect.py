"""``hydrolog inspect``: text and JSON on usable logs, listing on unusable ones, errors on bad input."""

from __future__ import annotations

import json

import numpy as np
from click.testing import CliRunner

from hydrolog.cli.main import cli
from hydrolog.io import write_log
import hydrolog_tests_io_helpers as _h  # tests/io/conftest.py, loaded by tests/cli/conftest.py

make_log = _h.make_log


def _run(*args):
    return CliRunner().invoke(cli, ["inspect", *map(str, args)])


def test_inspect_mcap_text(tmp_path):
    log = make_log(n=81)
    p = tmp_path / "run.mcap"
    write_log(log, p)
    out = _run(p)
    assert out.exit_code == 0, out.output
    assert "mcap, map ros_default" in out.output
    assert f"{len(log)} rows over {log.duration:.3f} s" in out.output
    assert "/joint_states" in out.output and "sensor_msgs/msg/JointState" in out.output
    assert "q2: 1 NaN value(s) kept as NaN" in out.output
    assert "usable for estimation and tracking" in out.output


def test_inspect_json_figures_match_the_table(tmp_path):
    log = make_log(n=81)
    p = tmp_path / "run.csv"
    write_log(log, p)
    out = _run("--json", p)
    assert out.exit_code == 0, out.output
    d = json.loads(out.output)
    assert d["format"] == "csv" and d["rows"] == len(log) and d["usable"] is True
    ch = {c["name"]: c for c in d["channels"]}
    np.testing.assert_allclose(ch["pa3"]["max"], log.frame["pa3"].max())
    np.testing.assert_allclose(ch["q1"]["rate_hz"], (len(log) - 1) / log.duration)
    assert ch["q2"]["count"] == len(log) - 1 and ch["q2"]["nan_runs"] == 1
    assert ch["pa1"]["unit"] == "Pa" and ch["q1"]["unit"] == "rad"
    assert d["needs"] == {}


def test_inspect_says_what_a_log_lacks(tmp_path):
    log = make_log(n=40, extra=False)
    log = type(log)(log.frame.drop(columns=[c for c in log.frame.columns if c.startswith("pb")]),
                    log.meta)
    p = tmp_path / "nopb.bag"
    write_log(log, p)
    out = _run(p)
    assert out.exit_code == 0, out.output
    assert "estimation needs: pb1-4 <- /hydraulics/j1/pressure_b" in out.output
    assert "tracking needs" not in out.output


def test_inspect_can_with_the_dbc_names(tmp_path):
    p = tmp_path / "bus.log"
    write_log(make_log(n=30), p)
    out = _run(p)
    assert out.exit_code == 0, out.output
    assert "JointAngles12" in out.output and "0x100" in out.output


def test_inspect_missing_file_and_bad_map(tmp_path):
    out = _run(tmp_path / "nope.mcap")
    assert out.exit_code == 1 and out.output.startswith("Error: ") and "no such file" in out.output
    p = tmp_path / "run.mcap"
    write_log(make_log(n=10), p)
    out = _run(p, "--map", "no_such_map")
    assert out.exit_code == 1 and "Error: no_such_map: no such channel map" in out.output
