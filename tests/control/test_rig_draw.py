"""benchmarks/rig_draw.py: the drawn arms are valid rig files the scenarios fit, built unlike the
shipped rigs, and the rule derives finite gains for each (docs/drawn-rigs.md)."""

import dataclasses
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from hydrolog.control.tuning import derive_diarc, derive_pid
from hydrolog.rig import load_rig
from hydrolog.sim import load_scenario

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "rig_draw.py"
_spec = importlib.util.spec_from_file_location("rig_draw", _PATH)
rig_draw = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(rig_draw)


@pytest.mark.parametrize("seed", [1, 2])
def test_a_drawn_rig_is_a_valid_file_the_scenarios_fit(tmp_path, seed):
    (path,) = rig_draw.write_rigs(tmp_path, [seed])
    rig = load_rig(path)
    assert rig == rig_draw.draw_rig(seed).replace(source=str(path))  # the file says what was drawn
    lo, hi = np.array([j.q_min for j in rig.joints]), np.array([j.q_max for j in rig.joints])
    for name in ("paper_sim", "slew_heavy"):
        wp = load_scenario(name).trajectory.waypoints
        assert np.all(wp >= lo) and np.all(wp <= hi), name
    g = derive_diarc(rig)
    p = derive_pid(rig, g.scan)
    for v in (*dataclasses.astuple(g.gains), g.d1_max, g.d2_max, p.gains.kp, p.gains.kff):
        assert np.all(np.isfinite(v)) and np.all(np.array(v) > 0)


def test_draws_differ_in_build_and_are_reproducible():
    rigs = [rig_draw.draw_rig(s) for s in range(1, 13)]
    assert rig_draw.draw_rig(5) == rigs[4]
    assert {r.joints[0].actuator.kind for r in rigs} == {"rotary", "cylinder"}
    assert len({r.sample_time for r in rigs}) >= 3 and len({j.actuator.bore for r in rigs for j in r.joints}) >= 3
    assert rig_draw.parse_seeds("1-3,7") == [1, 2, 3, 7]


def test_the_velocity_loop_keeps_a_gain_margin_at_every_poses_resonance():
    """k2 is set in the heaviest pose; in every pose and payload of the scan the velocity loop's gain
    at that pose's hydraulic resonance, k2 / (M_ii omega_h) through the tracker's response there,
    stays at most 1/2 (docs/tuning.md).  Seed 108 (5 ms, a soft rotary slew, a fast valve) is a
    draw where this caps k2 on every joint."""
    from hydrolog.control.filters import velocity_response

    rig = rig_draw.draw_rig(108)
    g = derive_diarc(rig)
    s = g.scan
    gain = np.array(g.gains.k2) / (s.M_grid * s.omega_h_grid) * velocity_response(
        g.velocity_bandwidth, rig.sample_time, s.omega_h_grid)
    assert np.all(gain <= 0.5 * (1 + 5e-3))  # 3 significant digits
    heavy = 2 * 0.4 * 2 * np.array(g.gains.k1) * s.M_max  # 2 zeta_2 omega_2 M_max
    assert g.gains.k2[0] < 0.5 * heavy[0]  # the cap binds on joint 1


@pytest.mark.parametrize("seed", [1, 304])
def test_a_drawn_rig_states_its_valves_overlap_and_the_plants_lies_within_its_tolerance(seed):
    rig = rig_draw.draw_rig(seed)
    stated, true, tol = rig.hydraulics.valve_deadband, rig.plant.valve_deadband, rig.tolerances.valve_deadband
    assert stated > 0 and stated != true
    assert abs(true - stated) <= tol * stated * (1 + 1e-3)  # stated rounded to 0.1 mV
    assert derive_diarc(rig).deadband_comp == pytest.approx(stated, rel=5e-3)  # the controller gets the stated figure, not the truth
