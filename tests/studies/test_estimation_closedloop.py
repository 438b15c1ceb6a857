"""Estimation studies with C2 in the loop: one closed-loop run per rig file, C2 modelling on it."""

from pathlib import Path

import numpy as np
import pytest

from hydrolog.studies import estimation as S
from hydrolog.studies import load_recipe

REPO = Path(__file__).resolve().parents[2]


def test_closed_loop_is_the_controllers_that_carry_the_estimator():
    assert S.closed_loop({"controller": "diarc"})
    assert S.closed_loop({"controller": "diarc-noload"})
    assert not S.closed_loop({"controller": "pid"})


@pytest.fixture(scope="module")
def heavier_rig(tmp_path_factory):
    """A rig file that differs from lab4dof (link 2 believed 20 % heavier)."""
    src = (REPO / "recipes" / "rigs" / "lab4dof.toml").read_text()
    assert src.count("mass = 5.0 ") == 1
    p = tmp_path_factory.mktemp("rig") / "heavier.toml"
    p.write_text(src.replace("mass = 5.0 ", "mass = 6.0 "))
    return str(p)


def test_each_rig_file_gets_its_own_closed_loop_run(tmp_path, heavier_rig):
    from hydrolog.estimation import estimate_log
    from hydrolog.rig import load_rig
    from hydrolog.sim import simulate

    nominal = load_rig("lab4dof").source
    job = {"scenario": "paper_p2p", "mass": 2.5, "seed": 4, "rig": "lab4dof", "rig_seed": None,
           "controller": "diarc", "duration": 2.0, "log_cache": str(tmp_path / "logs"),
           "rigs": {"nominal": nominal, "heavier": heavier_rig}}
    out = S.run_job(job)
    assert out["closed_loop"] is True
    # two runs cached, one per model file
    assert len(list((tmp_path / "logs").glob("*.csv"))) == 2
    finals = {}
    for label, path in job["rigs"].items():
        log = simulate("paper_p2p", controller="diarc", load_mass=2.5, duration=2.0, seed=4,
                       controller_options={"model_rig": path})
        finals[label] = float(estimate_log(log, load_rig(path)).stats["mass_kg"])
        np.testing.assert_allclose(out["by_rig"][label]["final_kg"], finals[label], rtol=1e-9)
    assert finals["nominal"] != finals["heavier"]
    # the cache gives back the same figures
    again = S.run_job(job)
    for label in job["rigs"]:
        np.testing.assert_allclose(again["by_rig"][label]["final_kg"], out["by_rig"][label]["final_kg"],
                                   rtol=1e-9)


def test_pid_runs_once_for_every_rig_file(tmp_path, heavier_rig):
    from hydrolog.rig import load_rig

    job = {"scenario": "paper_p2p", "mass": 2.5, "seed": 4, "rig": "lab4dof", "rig_seed": None,
           "controller": "pid", "duration": 2.0, "log_cache": str(tmp_path / "logs"),
           "rigs": {"nominal": load_rig("lab4dof").source, "heavier": heavier_rig}}
    out = S.run_job(job)
    assert out["closed_loop"] is False
    assert len(list((tmp_path / "logs").glob("*.csv"))) == 1


@pytest.mark.parametrize("name", ["table3_diarc", "load_changes_diarc", "handling_diarc",
                                  "table3_rigseed_diarc"])
def test_closed_loop_recipes_put_c2_in_the_loop(name):
    rec = load_recipe(name)
    assert rec["controller"] == "diarc"
    plain = load_recipe(name.replace("_diarc", ""))
    # the same study as the PID one, only the controller differs
    assert {k: v for k, v in rec.items() if k not in ("controller", "_source")} == \
        {k: v for k, v in plain.items() if k not in ("controller", "_source")}
