"""Scenarios: the shipped files load and fit the rig; bad files name the key; trajectories."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hydrolog.errors import ConfigError
from hydrolog.sim.scenario import (SCENARIO_NAMES, load_scenario, parse_schedule,
                                   scenario_from_dict, validate_scenario)
from hydrolog.sim.trajectory import P2P, LoadSchedule, min_jerk

GOOD = {"duration": 10.0, "trajectory": {"waypoints_deg": [[0, 20, -60, 0], [10, 30, -70, 10]],
                                         "move_time": 2.0, "dwell": 1.0}}


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_shipped_scenarios_fit_the_rig_and_the_pump(rig, name):
    sc = load_scenario(name)
    assert sc.name == name
    chk = validate_scenario(sc, rig)
    assert np.all(chk.joint_margin > np.deg2rad(5))  # inside the joint ranges with room to spare
    assert np.all(chk.stroke_margin > 0.02)  # and 2 cm from either end stop
    assert chk.demand_ratio < 0.8  # the reference alone asks for < 80 % of the 12 L/min


@pytest.mark.parametrize("name", ["load_steps", "load_switch", "handling"])
def test_load_changes_happen_while_the_arm_dwells(name):
    sc = load_scenario(name)
    times = sc.load.times[1:]
    assert len(times) >= 1
    _, qd, _ = sc.trajectory.evaluate(np.concatenate([times - 0.3, times, times + 0.3]))
    assert np.all(qd == 0.0)


def test_scenario_figures_match_the_brief():
    steps = load_scenario("load_steps")
    np.testing.assert_array_equal(np.unique(steps.load.masses), [0.0, 2.5, 5.0, 7.5])
    switch = load_scenario("load_switch")
    np.testing.assert_array_equal(np.unique(switch.load.masses), [0.0, 2.5])
    sim = load_scenario("paper_sim")
    assert sim.payload_radius == 0.04 and sim.load.mass_at(0.0) == 10.0
    p2p = load_scenario("paper_p2p")
    assert p2p.duration >= 120 and p2p.trajectory.cyclic
    # every joint moves in paper_p2p, and the elevation of link 2 varies
    wp = p2p.trajectory.waypoints
    assert np.all(np.ptp(wp, axis=0) > np.deg2rad(20))


@pytest.mark.parametrize("change, match", [
    ({"bogus": 1}, "unknown key 'bogus'"),
    ({"duration": None}, "missing key 'duration'"),
    ({"duration": -1.0}, "'duration' must be positive"),
    ({"trajectory": {"waypoints_deg": [[0, 0, 0]], "move_time": 1, "dwell": 1}}, "waypoints_deg"),
    ({"trajectory": {**GOOD["trajectory"], "speed": 1}}, "unknown key 'trajectory.speed'"),
    ({"trajectory": {**GOOD["trajectory"], "move_time": [1, 2, 3]}}, "one value per waypoint"),
    ({"trajectory": {**GOOD["trajectory"], "move_time": 0}}, "move_time' must be positive"),
    ({"load_schedule": [[0, -1]]}, "negative"),
    ({"load_schedule": [[5, 1], [1, 2]]}, "times must increase"),
])
def test_bad_scenario_names_the_key(change, match):
    d = {**GOOD, **change}
    d = {k: v for k, v in d.items() if v is not None}
    with pytest.raises(ConfigError, match=match):
        scenario_from_dict(d, "bad.toml")


def test_unknown_scenario_name_lists_the_known_ones():
    with pytest.raises(ConfigError, match="paper_p2p"):
        load_scenario("no_such_scenario")


def test_trajectory_outside_the_joint_range_is_refused(rig):
    sc = scenario_from_dict({**GOOD, "trajectory": {**GOOD["trajectory"],
                                                     "waypoints_deg": [[0, 20, -60, 0], [0, 80, -60, 0]]}})
    with pytest.raises(ConfigError, match="leaves joint j2's range"):
        validate_scenario(sc, rig)


def test_parse_schedule_string_and_errors():
    s = parse_schedule("0:0, 60:2.5,120:5")
    np.testing.assert_array_equal(s.times, [0, 60, 120])
    assert s.mass_at(59.999) == 0.0 and s.mass_at(60.0) == 2.5 and s.mass_at(1e6) == 5.0
    with pytest.raises(ConfigError, match="'x' is not T:KG"):
        parse_schedule("0:1,x")
    with pytest.raises(ConfigError, match="no entries"):
        parse_schedule("")


def test_min_jerk_boundary_conditions():
    s, ds, dds = min_jerk(np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(s, [0, 0.5, 1])
    np.testing.assert_allclose(ds[[0, 2]], 0, atol=1e-15)
    np.testing.assert_allclose(dds[[0, 2]], 0, atol=1e-15)
    assert ds[1] == pytest.approx(1.875)


@settings(max_examples=30, deadline=None)
@given(t=st.floats(0.0, 60.0))
def test_trajectory_derivatives_match_finite_differences(t):
    traj = load_scenario("paper_p2p").trajectory
    h = 1e-5
    q, qd, qdd = traj.evaluate(np.array([t - h, t, t + h]))
    np.testing.assert_allclose(qd[1], (q[2] - q[0]) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(qdd[1], (qd[2] - qd[0]) / (2 * h), atol=1e-4)


def test_cyclic_trajectory_repeats_and_visits_its_waypoints():
    wp = np.deg2rad([[0, 20, -60, 0], [10, 30, -70, 10], [-5, 25, -50, 5]])
    traj = P2P(wp, np.array([2.0, 2.0, 2.0]), np.array([1.0, 0.5, 0.5]), cyclic=True)
    assert traj.period == 8.0
    q, _, _ = traj.evaluate(np.array([0.5, 3.2, 5.7, 8.5, 16.5]))
    np.testing.assert_allclose(q[0], wp[0])
    np.testing.assert_allclose(q[1], wp[1])
    np.testing.assert_allclose(q[2], wp[2])
    np.testing.assert_allclose(q[3], q[0])
    np.testing.assert_allclose(q[4], q[0])
    held = P2P(wp, np.array([2.0, 2.0, 2.0]), np.array([1.0, 0.5, 0.5]), cyclic=False)
    np.testing.assert_allclose(held.evaluate(np.array([100.0]))[0][0], wp[-1])


def test_load_schedule_from_pairs_holds_the_first_mass_from_zero():
    s = LoadSchedule.from_pairs([(2.0, 1.0), (5.0, 3.0)])
    assert s.mass_at(0.0) == 1.0 and s.mass_at(5.0) == 3.0
