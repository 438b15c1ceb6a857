"""Controller studies: the acceptance arithmetic and a short end-to-end run."""

import json

import numpy as np
import pytest

from hydrolog.control.tuning import derive_diarc
from hydrolog.errors import ConfigError
from hydrolog.rig import load_rig
from hydrolog.studies import run_study
from hydrolog.studies.controllers import (c3_carries_payload, c3_payload_share, controllers_acceptance,
                                          handling_acceptance, rigs_acceptance, run_job)


def _table(c1, c2, c3):
    return {k: {"max_error_deg": v} for k, v in (("C1", c1), ("C2", c2), ("C3", c3))}


def test_controllers_acceptance_orders_and_reductions():
    acc = controllers_acceptance(_table([0.4, 0.4, 0.4, 0.4], [0.1, 0.1, 0.2, 0.15], [0.2, 0.2, 0.3, 0.2]))
    assert acc["all_ordered"]
    np.testing.assert_allclose(acc["reduction_vs_c3_pct"], [50.0, 50.0, 100 / 3, 25.0])
    np.testing.assert_allclose(acc["reduction_vs_c1_pct"], [75.0, 75.0, 50.0, 62.5])
    assert acc["reduction_vs_c3_ge_25pct_joints_2_4"]
    acc = controllers_acceptance(_table([0.4, 0.4, 0.25, 0.4], [0.1, 0.1, 0.2, 0.16], [0.2, 0.2, 0.3, 0.2]))
    assert acc["order_c2_lt_c3_lt_c1"] == [True, True, False, True]
    assert not acc["reduction_vs_c3_ge_25pct_joints_2_4"]  # joint 4: 20 %


def test_handling_acceptance():
    row = lambda m, mx, p95, cm, cp: {"mass_kg": m, "max_error_deg": mx, "p95_deg": p95,  # noqa: E731
                                      "cart_max_cm": cm, "cart_p95_cm": cp}
    ok = [row(2.5, [0.5, 0.3, 0.3, 0.3], [0.1] * 4, 0.8, 0.3), row(5.0, [0.55, 0.3, 0.3, 0.3], [0.1] * 4, 0.9, 0.3)]
    acc = handling_acceptance(ok)
    assert acc["joint_within_limits"] and acc["cartesian_within_limits"] and acc["heavy_within_20pct_of_light"]
    np.testing.assert_allclose(acc["heavy_vs_light_joint_change_pct"], 10.0)
    bad = [row(2.5, [0.5] * 4, [0.25] * 4, 0.8, 0.3), row(5.0, [0.7] * 4, [0.1] * 4, 1.2, 0.3)]
    acc = handling_acceptance(bad)
    assert not acc["joint_within_limits"] and not acc["cartesian_within_limits"]
    assert not acc["heavy_within_20pct_of_light"]


def test_short_controllers_study(tmp_path, self_contained_html):
    rec = tmp_path / "c.toml"
    rec.write_text('kind = "controllers"\nscenario = "paper_sim"\nseeds = [0]\nduration = 2.0\n'
                   'table1_sample_times = [0.025]\ntable1_duration = 1.0\ncalibrate = false\n')
    data = run_study(rec, tmp_path / "out", jobs=1)
    md = (tmp_path / "out" / "controllers.md").read_text()
    assert "| C2 | Joint-1 |" in md and "vs C3" in md and "Table 1 gains" in md
    assert "![" in md and "(tracking_errors.png)" in md
    page = self_contained_html(tmp_path / "out" / "controllers.html")
    assert "<td>C2</td><td>Joint-1</td>" in page and "Table 1 gains" in page
    assert (tmp_path / "out" / "tracking_errors.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    back = json.loads((tmp_path / "out" / "controllers.json").read_text())
    assert not any("series" in r for r in back["runs"])  # the figure's arrays stay out of the JSON
    assert set(back["table2"]) == {"C1", "C2", "C3"}
    assert len(data["acceptance"]["reduction_vs_c3_pct"]) == 4
    assert [r["sample_time"] for r in back["runs"] if r.get("label") == "table1"] == [0.025]


def test_recipe_errors(tmp_path):
    rec = tmp_path / "c.toml"
    rec.write_text('kind = "controllers"\nseeds = [0]\nduraton = 2.0\n')
    with pytest.raises(ConfigError, match="unknown key 'duraton'"):
        run_study(rec, tmp_path / "out")
    rec.write_text('kind = "controllers"\ncalibrate = 1\n')
    with pytest.raises(ConfigError, match="'calibrate' must be true or false"):
        run_study(rec, tmp_path / "out")
    rec.write_text('kind = "controllers"\ncontrollers = ["pid", "diarc"]\n')
    with pytest.raises(ConfigError, match="'controllers' must be pid, diarc and diarc-noload"):
        run_study(rec, tmp_path / "out")


def test_rigs_acceptance_checks_each_figure():
    t = _table([0.3, 0.3, 0.3, 0.3], [0.1, 0.1, 0.1, 0.1], [0.1, 0.2, 0.2, 0.2])
    acc = rigs_acceptance(t, {"C1": 0.0, "C2": 0.01, "C3": 0.0})
    assert acc["all"] and acc["reduction_vs_c3_pct"][1] == pytest.approx(50.0)
    assert not rigs_acceptance(t, {"C1": 0.0, "C2": 0.06, "C3": 0.0})["saturation_le_5pct"]
    t2 = _table([0.3, 0.3, 0.3, 0.3], [0.1, 0.25, 0.1, 0.1], [0.1, 0.4, 0.2, 0.2])
    a2 = rigs_acceptance(t2, {"C1": 0.0})
    assert not a2["c2_le_0.2deg"] and a2["c2_cuts_c3_25pct_j2_4"] and not a2["all"]
    t3 = _table([0.3, 0.3, 0.3, 0.3], [0.1, 0.1, 0.1, 0.1], [0.1, 0.12, 0.2, 0.2])
    assert not rigs_acceptance(t3, {"C1": 0.0})["c2_cuts_c3_25pct_j2_4"]


def test_c3_carries_the_payload_where_its_torque_fits_under_d1_max():
    assert c3_carries_payload([0.0, 80.0, 12.0, 16.2], [10.0, 30.0, 20.0, 16.2]) == [True, False, True, True]
    np.testing.assert_allclose(c3_payload_share([0.0, 80.0, 12.0, 16.2], [10.0, 30.0, 20.0, 16.2]),
                               [1.0, 0.375, 1.0, 1.0])


def test_run_job_gives_the_payload_torque_over_the_run():
    """|G(q, m) - G(q, 0)| per joint, the worst over the run's poses: the payload's own gravity
    torque, which C3's d1_hat may carry where it fits under d1_max."""
    job = {"scenario": "paper_sim", "rig": "lab4dof", "controller": "diarc-noload", "seed": 0, "mass": 5.0,
           "schedule": "0:5.0", "duration": 1.0, "estimate": False, "payload_torque": True}
    out = run_job(job)
    from hydrolog.rig import load_rig
    from hydrolog.sim import simulate

    rig = load_rig("lab4dof")
    q = simulate("paper_sim", rig=rig, controller="diarc-noload", load_schedule="0:5.0", duration=1.0).block("q")
    want = np.abs(rig.arm.gravity(q, 5.0) - rig.arm.gravity(q, 0.0)).max(0)
    np.testing.assert_allclose(out["payload_torque_nm"], want)
    assert out["payload_torque_nm"][0] == pytest.approx(0.0, abs=1e-9)  # the slew: no gravity
    assert out["payload_torque_nm"][1] > 40.0  # 5 kg at ~1 m on the boom


def test_short_study_over_rigs(tmp_path):
    rec = tmp_path / "r.toml"
    rec.write_text('kind = "controllers_rigs"\nrigs = ["lab4dof", "bench4dof"]\nload_masses = [5.0]\n'
                   'seeds = [0]\nduration = 0.5\nreference_rig = "lab4dof"\njoint1_scenario = "slew_heavy"\n'
                   'joint1_duration = 0.5\ncalibrate = false\n')
    data = run_study(rec, tmp_path / "out", jobs=1)
    md = (tmp_path / "out" / "controllers_rigs.md").read_text()
    assert "## Rig lab4dof" in md and "## Rig bench4dof" in md and "hand-tuned" in md and "slew_heavy" in md
    assert set(data["rigs"]) == {"lab4dof", "bench4dof"}
    lab = data["rigs"]["lab4dof"]
    assert "derived_within_20pct_of_hand" in lab["acceptance"] and "joint1_c2_vs_c3_pct" in lab["acceptance"]
    assert "derived_within_20pct_of_hand" not in data["rigs"]["bench4dof"]["acceptance"]
    # C2 / C3 ran with the derived set on both rigs, the hand-tuned C2 only on the reference rig
    runs = json.loads((tmp_path / "out" / "controllers_rigs.json").read_text())["runs"]
    assert sum(r.get("label") == "hand" for r in runs) == 1
    assert (tmp_path / "out" / "joint1_bench4dof.png").exists()
    assert data["rig_seed"] is None and all(r.get("rig_seed") is None for r in runs)
    five = data["rigs"]["bench4dof"]["masses"]["5.0"]
    assert len(five["payload_torque_nm"]) == 4 and len(five["d1_max_nm"]) == 4
    assert five["c3_carries_payload"] == [a <= b for a, b in zip(five["payload_torque_nm"], five["d1_max_nm"])]
    assert five["c3_payload_share_under_d1_max"] == c3_payload_share(five["payload_torque_nm"], five["d1_max_nm"])


def test_study_over_rigs_with_verified_gains(tmp_path):
    """``verify_gains``: each rig's set is hydrolog tune --verify's, written beside the rig's runs, and
    C2 / C3 run it; a rig with no raised zero gets the rule's set with nothing checked."""
    rec = tmp_path / "r.toml"
    rec.write_text('kind = "controllers_rigs"\nrigs = ["lab4dof", "bench4dof"]\nload_masses = [5.0]\nseeds = [0]\n'
                   'duration = 0.5\ncalibrate = false\nverify_gains = true\nverify_duration = 2.0\n')
    data = run_study(rec, tmp_path / "out", jobs=1)
    lab, bench = (data["rigs"][k]["gain_check"] for k in ("lab4dof", "bench4dof"))
    assert lab["joints"] == [] and lab["raise_free_zero"] and len(lab["worst_deg"]) == 4
    assert bench["joints"] == [1] and len(bench["raised_deg"]) == 1 and bench["masses"] == [6.0, 12.0]
    from hydrolog.control.diarc import load_diarc_config

    cfg = load_diarc_config(bench["gains_file"])
    want = derive_diarc(load_rig("bench4dof"), raise_free_zero=bench["raise_free_zero"]).gains
    assert cfg.gains == want and cfg.rig == "bench4dof"
    assert bench["raise_free_zero"] == (bench["slow_deg"][0] >= bench["raised_deg"][0])
    md = (tmp_path / "out" / "controllers_rigs.md").read_text()
    assert "hydrolog tune --verify" in md


def test_study_over_rigs_runs_the_machine_of_its_rig_seed(tmp_path):
    """``rig_seed`` picks the physical machine drawn from each rig file (its valves' flow spread,
    masses, friction...): every run and the calibration use it; the lab's machine without it."""
    rec = tmp_path / "r.toml"
    body = ('kind = "controllers_rigs"\nrigs = ["lab4dof"]\nload_masses = [5.0]\nseeds = [0]\n'
            'duration = 3.0\ncalibrate = false\n')
    rec.write_text(body + "rig_seed = 3\n")
    data = run_study(rec, tmp_path / "a", jobs=1)
    assert data["rig_seed"] == 3 and {r["rig_seed"] for r in data["runs"]} == {3}
    rec.write_text(body)
    lab = run_study(rec, tmp_path / "b", jobs=1)
    t3 = data["rigs"]["lab4dof"]["masses"]["5.0"]["table2"]["C1"]["rmse_deg"]
    t7 = lab["rigs"]["lab4dof"]["masses"]["5.0"]["table2"]["C1"]["rmse_deg"]
    assert t3 != t7


def test_study_over_rigs_recipe_errors(tmp_path):
    rec = tmp_path / "r.toml"
    rec.write_text('kind = "controllers_rigs"\nrigs = ["lab4dof"]\nrig_seed = "seven"\n')
    with pytest.raises(ConfigError, match="rig_seed"):
        run_study(rec, tmp_path / "out", jobs=1)
    rec.write_text('kind = "controllers_rigs"\nrigs = ["lab4dof"]\nreference_rig = "bench4dof"\n')
    with pytest.raises(ConfigError, match="'reference_rig' must be one of 'rigs'"):
        run_study(rec, tmp_path / "out2", jobs=1)
