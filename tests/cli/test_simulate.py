"""`hydrolog simulate`: writes the log, prints figures (and --json), one-line errors."""

import json

from click.testing import CliRunner

from hydrolog.cli.main import cli
from hydrolog.io import read_log


def test_simulate_writes_a_log_and_prints_figures(tmp_path):
    out = tmp_path / "run.csv"
    res = CliRunner().invoke(cli, ["simulate", "handling", "--duration", "1", "--seed", "2", "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert "tracking" in res.output and "pump" in res.output and str(out) in res.output
    log = read_log(out)
    assert len(log) == 41 and log.meta.extra["seed"] == 2 and log.meta.extra["scenario"] == "handling"


def test_simulate_json(tmp_path):
    out = tmp_path / "run.csv"
    res = CliRunner().invoke(cli, ["simulate", "paper_p2p", "--duration", "1", "--load-mass", "5",
                                   "--ideal", "-o", str(out), "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    assert d["ideal"] is True and d["load_schedule"] == [[0.0, 5.0]] and d["samples"] == 41
    assert len(d["tracking"]["max_error_deg"]) == 4 and "pump_demand_ratio" in d["plant"]


def test_simulate_errors(tmp_path):
    r = CliRunner()
    res = r.invoke(cli, ["simulate", "no_such", "-o", str(tmp_path / "a.csv")])
    assert res.exit_code == 1 and res.output.startswith("Error: ") and "no such scenario" in res.output
    res = r.invoke(cli, ["simulate", "paper_p2p", "--load-schedule", "0:1,oops", "-o", str(tmp_path / "a.csv")])
    assert res.exit_code == 1 and "'oops' is not T:KG" in res.output
    res = r.invoke(cli, ["simulate", "paper_p2p", "--load-mass", "1", "--load-schedule", "0:1",
                         "-o", str(tmp_path / "a.csv")])
    assert res.exit_code == 2 and "not both" in res.output
    res = r.invoke(cli, ["simulate", "paper_p2p", "--duration", "1", "-o", str(tmp_path / "a.xyz")])
    assert res.exit_code == 1 and res.output.startswith("Error: ")
    assert not (tmp_path / "a.csv").exists()
