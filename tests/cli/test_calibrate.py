"""`hydrolog calibrate`: identify a perturbed rig from an empty-arm log; estimate takes the file."""

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "estimation"))
from synth import synth_log  # noqa: E402

from hydrolog.cli.main import cli  # noqa: E402
from hydrolog.io import write_log  # noqa: E402
from hydrolog.rig import load_rig  # noqa: E402


def _perturbed(rig):
    f = [1.0, 1.2, 1.2, 1.2]
    js = tuple(dataclasses.replace(j, link=dataclasses.replace(j.link, mass=j.link.mass * f[i]),
                                   friction=dataclasses.replace(j.friction, coulomb=0.0))
               for i, j in enumerate(rig.joints))
    return dataclasses.replace(rig, joints=js)


def test_calibration_recovers_link_masses_and_helps_the_estimate(tmp_path, rig):
    phys = _perturbed(rig)
    empty = tmp_path / "empty.csv"
    write_log(synth_log(phys, 0.0, duration=20, seed=21, noise=False), empty)
    out = tmp_path / "cal.toml"
    r = CliRunner().invoke(cli, ["calibrate", str(empty), "-o", str(out), "--json"])
    assert r.exit_code == 0, r.output
    rep = json.loads(r.output)
    got = [rep["identified"][f"m_{i}"] for i in (2, 3, 4)]
    np.testing.assert_allclose(got, [j.link.mass for j in phys.joints[1:]], rtol=0.03)
    text = out.read_text()
    assert text.startswith("# Calibrated by `hydrolog calibrate`") and "empty.csv" in text
    cal = load_rig(out)  # a valid rig file
    loaded = tmp_path / "load.csv"
    write_log(synth_log(phys, 2.5, duration=15, seed=22, noise=False), loaded)
    errs = {}
    for label, rf in (("cal", str(out)), ("nominal", "lab4dof")):
        r = CliRunner().invoke(cli, ["estimate", str(loaded), "--rig", rf, "--json"])
        assert r.exit_code == 0, r.output
        errs[label] = abs(json.loads(r.stdout)["mass_kg"] - 2.5)
    assert errs["cal"] < 0.05 < errs["nominal"] and errs["cal"] < errs["nominal"] / 3
    assert cal.joints[1].link.mass == pytest.approx(got[0])
    assert cal.calibration.endswith("empty.csv") and load_rig("lab4dof").calibration == ""
    # the parameters a log cannot tell are named; the clean synthetic log tells m_2..m_4
    assert not {"m_2", "m_3", "m_4"} & set(rep["at_bound"])
    # the human summary warns only when the rig file is nominal
    for rf, warned in ((str(out), False), ("lab4dof", True)):
        r = CliRunner().invoke(cli, ["estimate", str(loaded), "--rig", rf])
        assert r.exit_code == 0 and ("rig file not calibrated" in r.output) is warned, r.output
        r = CliRunner().invoke(cli, ["estimate", str(loaded), "--rig", rf, "--json"])
        assert json.loads(r.stdout)["rig_calibrated"] is not warned


def test_calibrate_names_parameters_on_their_bounds(tmp_path, rig):
    """Without seal friction in the plant, a rig whose friction is zero puts Fc on its 0 bound."""
    phys = _perturbed(rig)
    phys = dataclasses.replace(phys, joints=tuple(
        dataclasses.replace(j, friction=dataclasses.replace(j.friction, viscous=0.0)) for j in phys.joints))
    empty = tmp_path / "empty.csv"
    write_log(synth_log(phys, 0.0, duration=20, seed=21, noise=False), empty)
    r = CliRunner().invoke(cli, ["calibrate", str(empty), "-o", str(tmp_path / "c.toml")])
    assert r.exit_code == 0, r.output
    flagged = [ln.split()[0] for ln in r.output.splitlines() if "at its bound" in ln]
    assert flagged and set(flagged) <= {f"Fc_{i}" for i in range(1, 5)} | {f"Fv_{i}" for i in range(1, 5)}


def test_calibrate_refuses_a_loaded_log(tmp_path, rig):
    p = tmp_path / "loaded.csv"
    write_log(synth_log(rig, 5.0, duration=5, seed=23), p)
    r = CliRunner().invoke(cli, ["calibrate", str(p), "-o", str(tmp_path / "x.toml")])
    assert r.exit_code == 1 and "needs an empty-arm log" in r.output
    assert not (tmp_path / "x.toml").exists()


def test_calibrate_needs_an_output():
    r = CliRunner().invoke(cli, ["calibrate", "x.csv"])
    assert r.exit_code == 2 and "-o" in r.output


def test_calibrate_reads_the_valves_from_a_log_with_their_commands(tmp_path):
    """The sample empty-arm log has the valve commands: the summary gives each valve's rated flow and
    the spools' overlap, and the rig file written carries them, marked; a log without commands
    keeps the file's valves and says so."""
    samples = Path(__file__).resolve().parents[2] / "sample_logs"
    out = tmp_path / "cal.toml"
    r = CliRunner().invoke(cli, ["calibrate", str(samples / "p2p_empty.mcap"), "-o", str(out)])
    assert r.exit_code == 0, r.output
    valve_lines = [ln for ln in r.output.splitlines() if ln.strip().startswith("valve_")]
    assert len(valve_lines) == 4 and all("L/min rated (was" in ln for ln in valve_lines)
    assert "overlap" in r.output
    cal, nominal = load_rig(out), load_rig("lab4dof")
    ratios = [a.valve.kq / b.valve.kq for a, b in zip(cal.joints, nominal.joints)]
    np.testing.assert_allclose(ratios, [1.048, 1.041, 0.952, 0.918], atol=0.003)  # the lab machine's valves
    assert cal.hydraulics.valve_deadband == pytest.approx(0.1, abs=0.002)
    text = out.read_text()
    assert text.count("determined by the log's commands and pressures") == 4
    assert "the spools' overlap from the log's flows" in text and "the valves rated" not in text
    bare = tmp_path / "bare.csv"
    write_log(synth_log(nominal, 0.0, duration=10, seed=5), bare)  # angles and pressures only
    r = CliRunner().invoke(cli, ["calibrate", str(bare), "-o", str(tmp_path / "b.toml"), "--json"])
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)["valves"]["status"] is None
    assert [j.valve.kq for j in load_rig(tmp_path / "b.toml").joints] == [j.valve.kq for j in nominal.joints]
