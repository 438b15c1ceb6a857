"""hydrolog.sim.perturb: the valves' overlap of the physical rig (docs/tuning.md, "The valve deadband")."""

import dataclasses
from pathlib import Path

import pytest

from hydrolog.errors import ConfigError
from hydrolog.rig import load_rig
from hydrolog.sim.perturb import LAB_RIG_SEED, nominal_rig, perturb_rig


def _unpinned(rig):
    return rig.replace(plant=dataclasses.replace(rig.plant, valve_deadband=None))


def test_a_pinned_overlap_is_the_machines_on_every_seed():
    lab = load_rig("lab4dof")  # pins [plant] valve_deadband at its stated 0.1 V
    assert {perturb_rig(lab, s).rig.plant.valve_deadband for s in (LAB_RIG_SEED, 1, 2, 3)} == {0.1}


@pytest.mark.parametrize("seed", [LAB_RIG_SEED, 1, 2, 3, 11])
def test_an_unpinned_overlap_is_drawn_within_the_tolerance_and_moves_no_other_draw(seed):
    lab = load_rig("lab4dof")
    free = perturb_rig(_unpinned(lab), seed)
    pinned = perturb_rig(lab, seed)
    db = free.rig.plant.valve_deadband
    assert abs(db - 0.1) <= 0.2 * 0.1 and db != 0.1
    # every other parameter of the seed's machine is what it was before the overlap was drawn
    assert free.rig.replace(plant=pinned.rig.plant) == pinned.rig
    assert (free.inertia_scale == pinned.inertia_scale).all()
    assert perturb_rig(_unpinned(lab), seed).rig.plant.valve_deadband == db  # deterministic


def test_the_nominal_rig_has_the_stated_overlap_or_none():
    lab = _unpinned(load_rig("lab4dof"))
    assert nominal_rig(lab).rig.plant.valve_deadband == 0.1
    none = lab.replace(hydraulics=dataclasses.replace(lab.hydraulics, valve_deadband=None))
    assert nominal_rig(none).rig.plant.valve_deadband == 0.0


def _spools_free(rig):
    return rig.replace(plant=dataclasses.replace(rig.plant, spool_lag_scale=None))


def _lags(rig):
    return [j.valve.time_constant for j in rig.joints]


def test_pinned_spools_lag_as_stated_on_every_seed():
    lab = load_rig("lab4dof")  # pins [plant] spool_lag_scale at 1
    for s in (LAB_RIG_SEED, 1, 2, 3):
        assert _lags(perturb_rig(lab, s).rig) == _lags(lab)
    twice = lab.replace(plant=dataclasses.replace(lab.plant, spool_lag_scale=2.0))
    assert _lags(perturb_rig(twice, 5).rig) == [2.0 * x for x in _lags(lab)]


@pytest.mark.parametrize("seed", [LAB_RIG_SEED, 1, 2, 3, 11])
def test_unpinned_spools_are_drawn_within_the_tolerance_and_move_no_other_draw(seed):
    lab = load_rig("lab4dof")
    free = perturb_rig(_spools_free(lab), seed)
    pinned = perturb_rig(lab, seed)
    ratio = [a / b for a, b in zip(_lags(free.rig), _lags(lab))]
    assert all(abs(r - 1.0) <= lab.tolerances.valve_time_constant for r in ratio) and len(set(ratio)) == 4
    # the seed's machine is otherwise the one it was before the spools were drawn
    same = free.rig.replace(plant=pinned.rig.plant, joints=tuple(
        dataclasses.replace(j, valve=dataclasses.replace(j.valve, time_constant=p.valve.time_constant))
        for j, p in zip(free.rig.joints, pinned.rig.joints)))
    assert same == pinned.rig and (free.inertia_scale == pinned.inertia_scale).all()
    # the controller reads the file: the nominal rig keeps the stated lags
    assert _lags(nominal_rig(_spools_free(lab)).rig) == _lags(lab)


def test_a_bad_spool_pin_is_named(tmp_path):
    text = Path(load_rig("lab4dof").source).read_text()
    p = tmp_path / "bad.toml"
    p.write_text(text.replace("spool_lag_scale = 1.0", "spool_lag_scale = -1.0"))
    with pytest.raises(ConfigError, match="plant.spool_lag_scale"):
        load_rig(p)
