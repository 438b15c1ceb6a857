"""`hydrolog tune`: the derived config file, its comments, and never overwriting an input."""

import json
import shutil

from click.testing import CliRunner

from hydrolog.cli.main import cli
from hydrolog.control.diarc import load_diarc_config, make_diarc
from hydrolog.control.tuning import derive_diarc
from hydrolog.recipes import RECIPES
from hydrolog.rig import load_rig


def test_tune_writes_a_config_the_controller_takes_as_the_rigs_own(tmp_path):
    out = tmp_path / "diarc.toml"
    res = CliRunner().invoke(cli, ["tune", "yard4dof", "-o", str(out)])
    assert res.exit_code == 0, res.output
    text = out.read_text()
    for key in ("k1", "k2", "k3", "gamma1", "gamma2", "d1_max", "d2_max"):
        line = next(i for i, ln in enumerate(text.splitlines()) if ln.startswith(f"{key} = "))
        assert text.splitlines()[line + 1].startswith("#   j1: ")  # a comment per number
    cfg = load_diarc_config(out)
    rig = load_rig("yard4dof")
    g = derive_diarc(rig)
    assert cfg.rig == "yard4dof" and cfg.gain_set == "derived" and cfg.gains == g.gains and cfg.d2_max == g.d2_max
    default = load_diarc_config()
    assert (cfg.c3_estimator, cfg.eta1, cfg.omega_ratio) == (default.c3_estimator, default.eta1, default.omega_ratio)
    assert make_diarc(rig, config=out, use_estimator=False).config.gains == cfg.gains


def test_tune_json_and_stdout():
    res = CliRunner().invoke(cli, ["tune", "lab4dof", "--json"])
    assert res.exit_code == 0, res.output
    d = json.loads(res.output)
    assert d["rig"] == "lab4dof" and len(d["diarc"]["k2"]) == 4 and len(d["why"]["k1"]) == 4
    assert d["diarc"]["valve_lead"] == 3.0 and "valve_lead" in d["why"]  # as the file below states it
    res = CliRunner().invoke(cli, ["tune", "lab4dof"])
    assert res.exit_code == 0 and 'rig = "lab4dof"' in res.output and "\nvalve_lead = 3.0\n" in res.output


def test_tune_never_overwrites_its_input(tmp_path):
    rig = tmp_path / "myrig.toml"
    shutil.copy(RECIPES / "rigs" / "lab4dof.toml", rig)
    before = rig.read_text()
    res = CliRunner().invoke(cli, ["tune", str(rig), "-o", str(rig)])
    assert res.exit_code == 1 and res.output.startswith("Error: ") and "input" in res.output
    assert rig.read_text() == before
    res = CliRunner().invoke(cli, ["tune", "no_such_rig"])
    assert res.exit_code == 1 and res.output.startswith("Error: ")


def test_tune_derives_deadband_comp_and_warns_when_the_rig_states_no_overlap(tmp_path):
    res = CliRunner().invoke(cli, ["tune", "reach4dof"])
    assert res.exit_code == 0, res.output
    lines = res.output.splitlines()
    i = lines.index("deadband_comp = 0.12")  # the stated overlap
    assert "hydraulics.valve_deadband" in lines[i + 1] and "Warning" not in res.output
    old = tmp_path / "old.toml"
    old.write_text("\n".join(ln for ln in (RECIPES / "rigs" / "lab4dof.toml").read_text().splitlines()
                             if not ln.startswith(("valve_deadband = 0.1    # V: the valves'", "valve_deadband = 0.20",
                                                   "                        # real valves"))) + "\n")
    assert load_rig(old).hydraulics.valve_deadband is None
    res = CliRunner().invoke(cli, ["tune", str(old)])
    assert res.exit_code == 0, res.output
    assert "Warning:" in res.stderr and "states no valve overlap" in res.stderr
    assert "deadband_comp = 0.08  # as the default diarc.toml" in res.stdout


def test_tune_verify_on_a_rig_with_nothing_to_choose_writes_the_rules_set(tmp_path, monkeypatch):
    import hydrolog.sim.verify as verify

    rig = load_rig("lab4dof")
    jobs = verify.verify_jobs(rig, rig_seeds=(1,), masses=(6.0,))
    monkeypatch.setattr(verify, "verify_free_zero", lambda r: verify.choose(jobs, [[0.05, 0.3, 0.05, 0.05]]))
    out = tmp_path / "diarc.toml"
    res = CliRunner().invoke(cli, ["tune", "lab4dof", "--verify", "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert "nothing to choose" in res.stderr and "Warning: above 0.2 deg on j2" in res.stderr
    text = out.read_text()
    assert "# hydrolog tune --verify: C2 on paper_p2p" in text and "# Warning: above 0.2 deg on j2" in text
    assert load_diarc_config(out).gains == derive_diarc(rig).gains


def test_tune_verify_writes_the_zero_the_check_chose(tmp_path, monkeypatch):
    """The check's choice (here: the slow zero) is the set written, with its figures as comments."""
    import hydrolog.sim.verify as verify

    rig = load_rig("bench4dof")
    jobs = verify.verify_jobs(rig, rig_seeds=(1,), masses=(6.0,))
    monkeypatch.setattr(verify, "verify_free_zero",
                        lambda r: verify.choose(jobs, [[0.2 if j["raise_free_zero"] else 0.1] * 4 for j in jobs]))
    out = tmp_path / "diarc.toml"
    res = CliRunner().invoke(cli, ["tune", "bench4dof", "--verify", "-o", str(out), "--json"])
    assert res.exit_code == 0, res.output
    v = json.loads(res.stdout)["verify"]
    assert {k: v[k] for k in ("joints", "raised_deg", "slow_deg", "raise_free_zero", "worst_deg")} == {
        "joints": [1], "raised_deg": [0.2], "slow_deg": [0.1], "raise_free_zero": False, "worst_deg": [0.1] * 4}
    assert v["scenario"] == "paper_p2p" and v["rig_seeds"] == [1] and v["masses"] == [6.0]
    text = out.read_text()
    assert "kept slow" in text and "0.200 deg with d2_hat's zero raised" in text
    assert load_diarc_config(out).gains == derive_diarc(rig, raise_free_zero=False).gains
