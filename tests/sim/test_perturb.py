"""hydrolog.sim.perturb: the valves' overlap of the physical rig (docs/tuning.md, "The valve deadband")."""

import dataclasses

import pytest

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
