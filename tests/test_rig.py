"""Rig files: loading, validation with messages naming the key, and the TOML round trip."""

import pytest

from hydrolog.errors import ConfigError
from hydrolog.rig import RECIPES, load_rig, rig_to_toml


def test_lab_rig_loads_by_name_and_path(rig):
    assert rig.name == "lab4dof" and rig.n == 4
    assert load_rig(RECIPES / "rigs" / "lab4dof.toml") == rig
    assert rig.sample_time == 0.025
    assert rig.hydraulics.pump_flow == pytest.approx(12 / 60000)


def _text():
    return (RECIPES / "rigs" / "lab4dof.toml").read_text()


def test_missing_key_is_named(tmp_path):
    p = tmp_path / "r.toml"
    p.write_text(_text().replace("bore = 0.04             # m (docs/design.md: 40/20 mm lab drive)\n", ""))
    with pytest.raises(ConfigError, match=r"missing key 'joints\[1\]\.actuator\.bore'"):
        load_rig(p)


def test_unknown_key_and_bad_type_are_named(tmp_path):
    p = tmp_path / "r.toml"
    p.write_text(_text().replace("gravity = 9.81", "gravity = 9.81\ngravty = 1"))
    with pytest.raises(ConfigError, match="unknown key 'gravty'"):
        load_rig(p)
    p.write_text(_text().replace("gravity = 9.81", 'gravity = "high"'))
    with pytest.raises(ConfigError, match="'gravity' must be a number"):
        load_rig(p)


def test_bad_toml_and_missing_file(tmp_path):
    p = tmp_path / "r.toml"
    p.write_text("name = [")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_rig(p)
    with pytest.raises(ConfigError, match="no such rig file"):
        load_rig(tmp_path / "absent.toml")


def test_joint_range_must_fit_the_stroke(tmp_path):
    p = tmp_path / "r.toml"
    p.write_text(_text().replace("q_max = 1.2", "q_max = 2.6"))
    with pytest.raises(ConfigError, match=r"joints\[1\]\.q_max.*outside the stroke"):
        load_rig(p)


def test_toml_round_trip(rig, tmp_path):
    p = tmp_path / "copy.toml"
    p.write_text(rig_to_toml(rig, header="copy"))
    again = load_rig(p)
    assert again.replace(source="") == rig.replace(source="")


def test_tolerances_have_defaults_and_are_checked(tmp_path):
    import re

    text = re.sub(r"\[tolerances\].*?\n\n", "", _text(), flags=re.S)  # a file without the table
    p = tmp_path / "r.toml"
    p.write_text(text)
    assert "[tolerances]" not in text and load_rig(p).tolerances == load_rig("lab4dof").tolerances
    p.write_text(_text().replace("friction = 0.30 ", "friction = 1.5 "))
    with pytest.raises(ConfigError, match=r"'tolerances\.friction' must be >= 0 and below 1"):
        load_rig(p)
    p.write_text(_text().replace("link_mass = 0.10 ", "link_mass = 0.25 "))
    assert load_rig(p).tolerances.link_mass == 0.25


def test_wider_tolerances_widen_an_uncalibrated_interval_only(tmp_path, rig):
    import dataclasses
    from pathlib import Path

    from hydrolog.estimation import estimate_log
    from hydrolog.io import read_log

    log = read_log(Path(__file__).resolve().parent.parent / "sample_logs" / "p2p_5kg.csv")
    wide = rig.replace(tolerances=dataclasses.replace(rig.tolerances, link_mass=0.2))
    base, wider = (estimate_log(log, r).stats["ci95_tolerance_kg"] for r in (rig, wide))
    assert wider == pytest.approx(2 * base, rel=1e-6) and base > 0
    cal = wide.replace(calibration="a log")
    assert estimate_log(log, cal).stats["ci95_tolerance_kg"] == 0.0


def test_the_valves_stated_overlap_is_optional_checked_and_kept(tmp_path):
    """``hydraulics.valve_deadband`` (the datasheet overlap the controller may read) is optional, so a
    rig file written before it loads; ``[plant] valve_deadband`` (the simulated valves' own) too."""
    import re

    lab = load_rig("lab4dof")
    assert lab.hydraulics.valve_deadband == 0.1 and lab.tolerances.valve_deadband == 0.2
    p = tmp_path / "r.toml"
    old = re.sub(r"\nvalve_deadband = 0\.1 .*\n.*\n", "\n", _text(), count=1)  # the file before the figure
    p.write_text(old)
    assert load_rig(p).hydraulics.valve_deadband is None and load_rig(p).plant.valve_deadband == 0.1
    p.write_text(rig_to_toml(load_rig(p)))  # a figure not stated is not written
    assert load_rig(p).hydraulics.valve_deadband is None
    p.write_text(_text().replace("valve_deadband = 0.1    # V: the valves'", "valve_deadband = 12.0   # V: the valves'"))
    with pytest.raises(ConfigError, match=r"'hydraulics\.valve_deadband' must be a voltage in \[0, u_max = 10\) V"):
        load_rig(p)
    p.write_text(_text().replace("valve_deadband = 0.20 ", "valve_deadband = 1.2 "))
    with pytest.raises(ConfigError, match=r"'tolerances\.valve_deadband' must be >= 0 and below 1"):
        load_rig(p)
