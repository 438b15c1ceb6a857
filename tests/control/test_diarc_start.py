"""DIARC's smooth start: the payload from the static torque balance until the estimator learns."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hydrolog.control import Sample, make_controller
from hydrolog.control import diarc as D


def _pressures_holding(rig, q, m):
    """Chamber pressures (Pa) whose torque (eq. 2) holds the arm at rest at q with payload m."""
    tau = rig.arm.regressor(q, np.zeros(4), np.zeros(4)) @ rig.arm.theta(m)  # eq. 7 at rest
    acts = rig.actuators
    F = tau / acts.mu(q)
    pb = np.full(4, 40e5)
    pa = (F + pb * acts.area_b) / acts.area_a  # eq. 2: F_L = pa A_a - pb A_b
    np.testing.assert_allclose(acts.torque(q, pa, pb), tau, rtol=1e-9, atol=1e-9)
    return pa, pb


def _pose(rig, frac):
    js = rig.joints
    return np.array([j.q_min + f * (j.q_max - j.q_min) for j, f in zip(js, frac)])


@settings(max_examples=60)
@given(m=st.floats(0.0, 10.0), frac=st.lists(st.floats(0.2, 0.8), min_size=4, max_size=4))
def test_static_payload_recovers_the_mass_that_balances_the_torques(rig, m, frac):
    q = _pose(rig, frac)
    pa, pb = _pressures_holding(rig, q, m)
    w = np.ones(4)
    m_s = D.static_payload(rig.arm, rig.actuators, q, pa, pb, rig.arm.theta(0.0), w, rig.payload_max)
    np.testing.assert_allclose(m_s, min(m, rig.payload_max), atol=1e-6)


def test_static_payload_is_clipped_to_the_payload_bounds(rig):
    q = _pose(rig, [0.5] * 4)
    pa, pb = _pressures_holding(rig, q, 0.0)
    th = rig.arm.theta(0.0)
    heavy = th.copy()
    heavy[1:5] *= 1.5  # links believed heavier than they are: the balance asks for a negative payload
    assert D.static_payload(rig.arm, rig.actuators, q, pa, pb, heavy, np.ones(4), 10.0) == 0.0
    pa2, pb2 = _pressures_holding(rig, q, 30.0)
    assert D.static_payload(rig.arm, rig.actuators, q, pa2, pb2, th, np.ones(4), 10.0) == 10.0


def test_controller_uses_the_mean_static_seed_until_the_estimator_learns(rig):
    ctrl = make_controller("diarc", rig)
    q = _pose(rig, [0.5, 0.4, 0.6, 0.5])
    pa, pb = _pressures_holding(rig, q, 6.0)
    rng = np.random.default_rng(3)
    seen = []
    for k in range(40):  # 1 s at rest: warm-up (0.3 s), then the first block updates
        pak = pa + rng.normal(0, 3e3, 4)  # Pa: a pressure sensor's noise
        est = ctrl.estimator
        if est.n_updates == 0:
            seen.append(D.static_payload(rig.arm, rig.actuators, q, pak, pb, est.theta_hat, est.w, est.m_max))
        ctrl.step(Sample(t=k * rig.sample_time, q=q, pa=pak, pb=pb, qref=q))
        th = ctrl.theta_control()
        if est.n_updates == 0:
            # the plain function, averaged over the samples so far, is what the control law takes
            np.testing.assert_allclose(th[0], np.mean(seen), rtol=1e-12)
            np.testing.assert_allclose(th[0], 6.0, atol=0.3)
        else:
            assert th[0] == est.theta_hat[0]
    assert ctrl.estimator.n_updates > 0
    # reset forgets the seed
    ctrl.reset()
    assert ctrl.theta_control()[0] == 0.0


def test_c3_and_the_option_off_take_no_seed(rig):
    q = _pose(rig, [0.5] * 4)
    pa, pb = _pressures_holding(rig, q, 6.0)
    for ctrl in (make_controller("diarc-noload", rig), make_controller("diarc", rig, start_seed=False)):
        ctrl.step(Sample(t=0.0, q=q, pa=pa, pb=pb, qref=q))
        assert ctrl.theta_control()[0] == 0.0


@pytest.mark.parametrize("rig_seed", [11])
def test_smooth_start_cuts_the_start_up_transient_with_a_payload_in_the_gripper(rig_seed):
    from hydrolog.sim import simulate

    peaks = {}
    for on in (False, True):
        log = simulate("paper_sim", controller="diarc", duration=0.9, rig_seed=rig_seed, seed=2,
                       controller_options={"start_seed": on})
        e = np.degrees(np.abs(log.block("q") - log.block("qref")))
        peaks[on] = e.max(0)
    # 10 kg held from t = 0: without the seed the pitch joints sag while the estimate is 0
    assert np.all(peaks[True][1:] < 0.7 * peaks[False][1:]), peaks


def test_start_seed_is_read_from_the_config_file(tmp_path):
    from hydrolog.errors import ConfigError

    src = D.DEFAULT_CONFIG.read_text()
    assert D.load_diarc_config().start_seed is True
    off = tmp_path / "off.toml"
    off.write_text(src.replace("start_seed = true", "start_seed = false"))
    assert D.load_diarc_config(off).start_seed is False
    bad = tmp_path / "bad.toml"
    bad.write_text(src.replace("start_seed = true", "start_seed = 1"))
    with pytest.raises(ConfigError, match="common.start_seed' must be true or false"):
        D.load_diarc_config(bad)


@settings(max_examples=100)
@given(z=st.lists(st.floats(-50.0, 50.0), min_size=17, max_size=17))
def test_projection_of_theta_stays_in_the_box_and_keeps_what_is_inside(rig, z):
    ctrl = make_controller("diarc", rig)
    lo, hi = ctrl.theta_lo, ctrl.theta_hi
    th = rig.arm.theta(0.0) + np.asarray(z)
    p = D.project_theta(th, lo, hi)
    assert np.all(p >= lo) and np.all(p <= hi)
    inside = (th >= lo) & (th <= hi)
    np.testing.assert_array_equal(p[inside], th[inside])
    np.testing.assert_array_equal(D.project_theta(p, lo, hi), p)


class WildTheta:
    """An estimator stand-in whose friction estimates left the design's bounds."""

    def __init__(self, rig):
        self.rig = rig
        self.n_updates = 1
        self.reset()

    def reset(self):
        th = self.rig.arm.theta(4.0)
        th[9] *= 5.0  # Fv_1 read five times the rig file's
        th[6] = -3.0  # Fc_2 below zero
        self.theta_hat, self.m_hat, self.ci95, self.events = th, 4.0, (3.9, 4.1), []

    def update(self, sample):
        return None


def test_control_law_takes_the_estimate_projected_onto_its_parameter_box(rig):
    est = WildTheta(rig)
    for name, m_t in (("diarc", 4.0), ("diarc-noload", 0.0)):
        ctrl = make_controller(name, rig, estimator=est)
        th = ctrl.theta_control()
        want = D.project_theta(est.theta_hat, ctrl.theta_lo, ctrl.theta_hi)
        want[0] = m_t
        np.testing.assert_array_equal(th, want)
        np.testing.assert_allclose(th[9], 1.3 * rig.arm.theta(0.0)[9])  # +30 % of the rig's Fv_1
        assert th[6] == 0.7 * rig.arm.theta(0.0)[6]
        off = make_controller(name, rig, estimator=est, project_theta=False).theta_control()
        assert off[9] == est.theta_hat[9]
