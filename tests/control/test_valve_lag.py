"""The valve-lag compensation (hydrolog.control.valve_lag) against the spool's own lag."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from hydrolog.control.valve_lag import ValveLagCompensator, valve_lead_update

TAU = np.array([0.04, 0.012, 0.02, 0.008])
UMAX = np.full(4, 10.0)


def spool(tau, c, dt, x0=None):
    """The plant's spool (hydrolog.sim.plant): a first-order lag of the held command, exact per step."""
    x = np.zeros(len(tau)) if x0 is None else x0
    out = []
    for ck in c:
        x = x + (1 - np.exp(-dt / tau)) * (ck - x)
        out.append(x)
    return np.array(out)


def test_the_spool_moves_as_the_faster_lag_would():
    dt, ratio = 0.01, 3.0
    u = np.tile([2.0, -1.0, 0.5, 3.0], (40, 1))
    comp = ValveLagCompensator(TAU, ratio, UMAX)
    c = np.array([comp.update(uk, dt) for uk in u])
    assert_allclose(spool(TAU, c, dt), spool(TAU / ratio, u, dt), rtol=1e-12, atol=1e-12)
    assert_allclose(comp.x, spool(TAU, c, dt)[-1])
    # and faster than the spool left alone: after 2 samples the 40 ms spool is at 78 % of 2 V, not 39 %
    assert spool(TAU, c, dt)[1, 0] > 0.75 * 2.0 and spool(TAU, u, dt)[1, 0] < 0.4 * 2.0


def test_ratio_one_sends_the_command_unchanged_and_saturation_is_what_the_model_integrates():
    x = np.array([0.5, -0.2, 0.0, 1.0])
    u = np.array([1.0, 2.0, -3.0, 9.9])
    c, x1 = valve_lead_update(x, u, 0.02, TAU, 1.0, UMAX)
    assert_allclose(c, u)
    c, x1 = valve_lead_update(np.zeros(4), np.full(4, 9.0), 0.01, TAU, 3.0, UMAX)
    assert np.all(np.abs(c) <= UMAX) and c[0] == 10.0
    assert_allclose(x1, (1 - np.exp(-0.01 / TAU)) * c)  # the clipped command, not the wanted one


def test_the_class_calls_the_function():
    rng = np.random.default_rng(3)
    comp = ValveLagCompensator(TAU, 3.0, UMAX)
    x = np.zeros(4)
    for _ in range(50):
        u, dt = rng.uniform(-12, 12, 4), float(rng.uniform(0.005, 0.03))
        c_ref, x = valve_lead_update(x, u, dt, TAU, 3.0, UMAX)
        assert_allclose(comp.update(u, dt), c_ref)
    comp.reset()
    assert np.all(comp.x == 0)
    # a held sample: the spool keeps moving towards the command it holds
    c = comp.update(np.full(4, 2.0), 0.01)
    x0 = comp.x.copy()
    comp.hold(c, 0.01)
    assert_allclose(comp.x, spool(TAU, [c], 0.01, x0)[0])


@settings(max_examples=60, deadline=None)
@given(st.floats(0.002, 0.05), st.floats(1.0, 6.0), st.floats(0.003, 0.06), st.floats(-5, 5), st.floats(-5, 5))
def test_gain_on_a_step_lies_between_one_and_the_ratio(dt, ratio, tau, x0, u):
    c, _ = valve_lead_update(np.array([x0]), np.array([u]), dt, np.array([tau]), ratio, np.array([100.0]))
    gain = (c[0] - x0) / (u - x0) if abs(u - x0) > 1e-6 else 1.0
    assert 1.0 - 1e-9 <= gain <= ratio + 1e-9


def test_the_derived_set_turns_it_on_and_the_hand_tuned_set_leaves_it_off():
    from hydrolog.control.diarc import load_diarc_config, make_diarc
    from hydrolog.control.tuning import N_LEAD
    from hydrolog.rig import load_rig

    lab = load_rig("lab4dof")
    assert load_diarc_config().valve_lead == 1.0
    assert make_diarc(lab).valve_lag is None  # its hand-tuned set
    c = make_diarc(lab, gains="derived")
    assert c.config.valve_lead == N_LEAD and c.valve_lag is not None
    assert_allclose(c.valve_lag.tau_v, [j.valve.time_constant for j in lab.joints])


def test_a_bad_valve_lead_is_named(tmp_path):
    from hydrolog.control.diarc import load_diarc_config
    from hydrolog.errors import ConfigError
    from hydrolog.recipes import RECIPES

    text = (RECIPES / "controllers" / "diarc.toml").read_text().replace("valve_lead = 1.0", "valve_lead = 0.5")
    p = tmp_path / "d.toml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=r"d.toml: 'common.valve_lead' must be a number >= 1"):
        load_diarc_config(p)
