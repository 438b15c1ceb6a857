"""`--gains FILE` on simulate, replay and live: a `hydrolog tune -o` file runs as it stands on its own
rig, and is refused (one Error line) on another unless --force-gains (docs/cli.md, docs/tuning.md)."""

import json
import re

from click.testing import CliRunner

from hydrolog.cli.main import cli
from hydrolog.control import make_controller
from hydrolog.control.gainsfile import gains_file_options
from hydrolog.rig import load_rig


def _tuned(tmp_path, rig="bench4dof", k1=None):
    out = tmp_path / f"{rig}_diarc.toml"
    res = CliRunner().invoke(cli, ["tune", rig, "-o", str(out)])
    assert res.exit_code == 0, res.output
    if k1 is not None:  # a hand edit of the tuned file, so that the run can tell it was used
        text = re.sub(r"^k1 = \[.*\]$", f"k1 = [{k1}, {k1}, {k1}, {k1}]", out.read_text(), count=1, flags=re.M)
        out.write_text(text)
    return out


def _sim(args, duration="1"):
    return CliRunner().invoke(cli, ["simulate", "paper_sim", "--duration", duration, "--json", *args])


def test_the_file_is_what_the_controller_runs_on_its_own_rig(tmp_path):
    f = _tuned(tmp_path, k1=3.0)
    rig = load_rig("bench4dof")
    for name in ("diarc", "diarc-noload"):
        ctrl = make_controller(name, rig, use_estimator=False, **gains_file_options(f, rig, name))
        assert ctrl.config.gains.k1 == (3.0,) * 4 and ctrl.config.gain_set == "derived"
    # 2 s: the scenario dwells for its first second, then moves
    with_file = _sim(["--rig", "bench4dof", "--gains", str(f), "-o", str(tmp_path / "a.csv")], "2")
    assert with_file.exit_code == 0, with_file.output
    without = _sim(["--rig", "bench4dof", "-o", str(tmp_path / "b.csv")], "2")
    a, b = json.loads(with_file.output), json.loads(without.output)
    assert a["tracking"]["rmse_deg"] != b["tracking"]["rmse_deg"]  # k1 = 3 is not the derived set
    res = CliRunner().invoke(cli, ["replay", str(tmp_path / "a.csv"), "--rig", "bench4dof", "--gains", str(f), "--json"])
    assert res.exit_code == 0, res.output
    assert max(json.loads(res.output)["command"]["max_diff_v"]) == 0.0  # the same gains give the same commands


def test_a_file_for_another_rig_is_refused_unless_forced(tmp_path):
    f = _tuned(tmp_path)
    for cmd in (["simulate", "paper_sim", "--duration", "1", "-o", str(tmp_path / "c.csv")],
                ["live", "--can", "--emulate", "load_steps", "--duration", "0.5"]):
        res = CliRunner().invoke(cli, [*cmd, "--rig", "lab4dof", "--gains", str(f)])
        assert res.exit_code == 1
        lines = res.output.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("Error: ") and "'bench4dof'" in lines[0] and "'lab4dof'" in lines[0]
        assert "--force-gains" in lines[0]
    assert not (tmp_path / "c.csv").exists()
    res = _sim(["--rig", "lab4dof", "--gains", str(f), "--force-gains", "-o", str(tmp_path / "d.csv")])
    assert res.exit_code == 0, res.output
    assert json.loads(res.output)["controller"] == "diarc"


def test_gains_with_pid_or_force_without_a_file_is_refused(tmp_path):
    f = _tuned(tmp_path)
    res = _sim(["--rig", "bench4dof", "--controller", "pid", "--gains", str(f), "-o", str(tmp_path / "e.csv")])
    assert res.exit_code == 1 and "configures diarc and diarc-noload, not 'pid'" in res.output
    res = _sim(["--force-gains", "-o", str(tmp_path / "e.csv")])
    assert res.exit_code == 2 and "--force-gains needs --gains FILE" in res.output
    res = _sim(["--gains", str(tmp_path / "missing.toml"), "-o", str(tmp_path / "e.csv")])
    assert res.exit_code in (1, 2) and "missing.toml" in res.output
