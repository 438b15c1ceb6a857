"""The plant: rigid body against the Pinocchio-checked model, energy, statics, the implicit
step against its own refinement, end stops, pump limit, deadband and stiction."""

import dataclasses

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from hydrolog.sim.perturb import LAB_RIG_SEED, nominal_rig, perturb_rig
from hydrolog.sim.plant import (Plant, actuator_geometry, arm_rates, equilibrium_state, friction_secant,
                                make_bodies,
                                mechanical_energy, plant_params, plant_step, rigid_body)

angles = st.lists(st.floats(-1.5, 1.5), min_size=4, max_size=4).map(np.array)
rates = st.lists(st.floats(-2.0, 2.0), min_size=4, max_size=4).map(np.array)


def _bodies(rig, load, radius=0.0, scale=None):
    js = rig.joints
    return make_bodies(rig.arm.geom, [j.link.mass for j in js], [j.link.radius for j in js],
                       np.ones(4) if scale is None else scale, load, radius, rig.gravity)


@settings(max_examples=60, deadline=None)
@given(q=angles, qd=rates, load=st.floats(0.0, 12.0))
def test_rigid_body_equals_the_model(rig, q, qd, load):
    M, h = rigid_body(_bodies(rig, load), q, qd)
    np.testing.assert_allclose(M, rig.arm.mass_matrix(q, load), rtol=1e-11, atol=1e-12)
    h_ref = rig.arm.coriolis(q, qd, load) @ qd + rig.arm.gravity(q, load)
    np.testing.assert_allclose(h, h_ref, rtol=1e-10, atol=1e-10)


def test_payload_sphere_adds_its_rotational_inertia(rig):
    q = np.array([0.2, 0.5, -0.7, 0.3])
    m, R = 10.0, 0.04
    M_sphere, _ = rigid_body(_bodies(rig, m, R), q, np.zeros(4))
    M_point, _ = rigid_body(_bodies(rig, m, 0.0), q, np.zeros(4))
    I = 0.4 * m * R**2  # sphere: slew axis and pitch axes each see 2/5 m R^2
    expected = np.zeros((4, 4))
    expected[0, 0] = I
    expected[1:, 1:] = I
    np.testing.assert_allclose(M_sphere - M_point, expected, atol=1e-13)


def test_energy_conserved_in_a_frictionless_unactuated_swing(rig):
    phys = perturb_rig(rig, 3)
    r = phys.rig
    bd = make_bodies(r.arm.geom, [j.link.mass for j in r.joints], [j.link.radius for j in r.joints],
                     phys.inertia_scale, 4.0, 0.04, r.gravity)
    q0 = np.array([0.1, 0.6, -0.9, 0.4])
    qd0 = np.array([0.8, -0.5, 1.0, -1.5])

    def f(t, y):
        return np.concatenate([y[4:], arm_rates(bd, y[:4], y[4:], np.zeros(4))])

    sol = solve_ivp(f, (0.0, 5.0), np.concatenate([q0, qd0]), method="DOP853", rtol=1e-12, atol=1e-12,
                    dense_output=True)
    assert sol.success
    E0 = mechanical_energy(bd, q0, qd0)
    E = [mechanical_energy(bd, y[:4], y[4:]) for y in sol.sol(np.linspace(0, 5, 201)).T]
    swing = np.ptp([0.5 * y[4:] @ rigid_body(bd, y[:4], y[4:])[0] @ y[4:] for y in sol.y.T])
    assert swing > 1.0  # it really swings (J of kinetic energy exchanged)
    assert np.max(np.abs(np.array(E) - E0)) / abs(E0) < 1e-6


def test_geometry_hot_path_equals_actuator_set(rig):
    p = plant_params(nominal_rig(rig))
    for q in np.random.default_rng(0).uniform(-1.0, 1.0, (20, 4)):
        mu, x = actuator_geometry(p, q)
        np.testing.assert_allclose(mu, rig.actuators.mu(q), rtol=1e-13)
        np.testing.assert_allclose(x, rig.actuators.piston_position(q), atol=1e-15)


def _no_friction_rig(rig, leakage=0.0):
    joints = tuple(dataclasses.replace(j, friction=dataclasses.replace(j.friction, coulomb=0.0),
                                       actuator=dataclasses.replace(j.actuator, leakage=leakage))
                   for j in rig.joints)
    return rig.replace(joints=joints)


def test_closed_valve_holds_the_loaded_arm_with_pressures_balancing_gravity(rig):
    r = _no_friction_rig(rig)
    q0 = np.array([0.3, 0.4, -0.8, 0.2])
    plant = Plant(r, load_mass=5.0, ideal=True, q0=q0)
    s = plant.state
    # start off balance: 3 bar less on every cap side; the arm sags and must settle again
    plant.state = dataclasses.replace(s, pa=s.pa - 3e5)
    for _ in range(120):  # 3 s
        plant.step(np.zeros(4), 0.025)
    s = plant.state
    assert np.max(np.abs(s.qd)) < 1e-4
    assert 1e-5 < np.max(np.abs(s.q - q0)) < 0.02  # it sagged, and was held
    tau = r.actuators.torque(s.q, s.pa, s.pb)  # mu F_L, eq. 2
    G = r.arm.gravity(s.q, 5.0)
    np.testing.assert_allclose(tau[1:], G[1:], rtol=2e-3)
    assert abs(tau[0]) < 1e-2  # the slew joint carries no gravity


def test_equilibrium_state_is_at_rest(rig):
    plant = Plant(_no_friction_rig(rig), load_mass=2.5, ideal=True, q0=np.array([0.0, 0.5, -1.0, 0.3]))
    q0 = plant.state.q.copy()
    plant.step(np.zeros(4), 0.5)
    assert np.max(np.abs(plant.state.q - q0)) < 1e-6


def test_plant_class_equals_the_plain_step(rig):
    phys = perturb_rig(rig, LAB_RIG_SEED)
    plant = Plant(phys, load_mass=2.0, q0=np.array([0.1, 0.5, -0.9, 0.1]))
    p, bd = plant_params(phys), plant.bodies
    s = plant.state
    u = np.array([1.5, -2.0, 3.0, -0.5])
    for _ in range(25):
        s, _ = plant_step(p, bd, s, u, 1e-3)
    plant.step(u, 0.025)
    for f in ("q", "qd", "pa", "pb", "spool"):
        np.testing.assert_array_equal(getattr(plant.state, f), getattr(s, f))
    assert plant.state.ps == s.ps


def test_one_ms_step_agrees_with_a_twenty_times_finer_one(rig):
    r = _no_friction_rig(rig, leakage=2e-13)
    out = {}
    for dt in (1e-3, 5e-5):
        plant = Plant(r, load_mass=5.0, ideal=True, q0=np.array([0.0, 0.4, -0.9, 0.1]), dt=dt)
        for k in range(40):  # 1 s of a varying command
            plant.step(3.0 * np.sin(2 * np.pi * k * 0.025 + np.arange(4)), 0.025)
        out[dt] = plant.state
    a, b = out[1e-3], out[5e-5]
    assert np.max(np.abs(b.q - out[1e-3].q)) > 0  # they are different integrations
    np.testing.assert_allclose(a.q, b.q, atol=2e-3)
    np.testing.assert_allclose(a.pa, b.pa, rtol=0.05)
    np.testing.assert_allclose(a.pb, b.pb, rtol=0.05)


def test_end_stop_catches_a_cylinder_driven_into_it(rig):
    plant = Plant(perturb_rig(rig), load_mass=0.0, q0=np.array([0.0, 0.4, -0.9, -0.8]))
    for _ in range(80):  # joint 4 driven to full retraction for 2 s
        plant.step(np.array([0.0, 0.0, 0.0, -10.0]), 0.025)
    d = plant.diag
    assert d.end_stop_time[3] > 0.5
    assert 0 < d.max_penetration[3] < 1e-3  # stiff stop: under a millimetre into it
    assert np.all(d.end_stop_time[:3] == 0)
    _, x = actuator_geometry(plant.params, plant.state.q)
    assert -1e-3 < x[3] < 0
    assert abs(plant.state.qd[3]) < 1e-2  # resting on the stop


def test_pump_flow_limit_makes_the_supply_sag(rig):
    plant = Plant(perturb_rig(rig), load_mass=0.0, q0=np.array([0.0, 0.4, -0.9, 0.0]))
    p = plant.params
    for _ in range(8):  # 0.2 s with every valve wide open
        plant.step(np.array([10.0, 10.0, -10.0, 10.0]), 0.025)
    d = plant.diag
    assert d.max_draw > p.pump_flow  # the valves ask for more than the pump gives ...
    assert d.over_demand_time > 0.05
    assert d.min_ps < p.p_crack - 1e6  # ... so the supply pressure sags well below the relief
    assert d.pump_limited_time > 0.05
    assert np.all(d.end_stop_time == 0)


def test_plant_friction_is_stribeck_with_stiction_and_never_pushes(rig):
    p = plant_params(perturb_rig(rig))
    mu = rig.actuators.mu(np.array([0.0, 0.4, -0.9, 0.1]))
    v = np.linspace(-0.02, 0.02, 2001)  # m/s at the cylinder
    F = np.array([friction_secant(p, vv / mu, mu)[0] * (vv / mu) / mu for vv in v])  # N at the cylinder
    assert np.all(F * v[:, None] >= 0)  # dissipative
    k = np.argmax(F[:, 1])
    assert 0 < v[k] < 4 * p.v_s  # breakaway peak at a small velocity ...
    assert F[k, 1] > 1.2 * p.Fc_cyl[1]  # ... above the Coulomb level (Stribeck)
    np.testing.assert_allclose(F[-1], p.Fc_cyl + p.Fv_cyl * 0.02, rtol=1e-3)  # Coulomb + viscous when sliding
    S, _ = friction_secant(p, np.zeros(4), mu)
    assert np.all(np.isfinite(S)) and np.all(S > 0)  # the secant slope at rest: stiction, no NaN


def test_deadband_holds_the_arm_against_a_small_command(rig):
    q0 = np.array([0.0, 0.4, -0.9, 0.1])
    real = Plant(perturb_rig(rig), load_mass=2.0, q0=q0)
    ideal = Plant(rig, load_mass=2.0, ideal=True, q0=q0)
    u = np.full(4, 0.08)  # below the 0.1 V deadband
    for _ in range(40):
        real.step(u, 0.025)
        ideal.step(u, 0.025)
    assert np.max(np.abs(real.state.q - q0)) < 2e-4
    assert np.min(np.abs(ideal.state.q - q0)) > 1e-3  # without deadband the same command moves it


def test_equilibrium_pressures_hold_gravity(rig):
    p = plant_params(nominal_rig(rig), ideal=True)
    bd = _bodies(rig, 3.0)
    q = np.array([0.2, 0.6, -1.1, 0.4])
    s = equilibrium_state(p, bd, q)
    np.testing.assert_allclose(rig.actuators.torque(q, s.pa, s.pb), rig.arm.gravity(q, 3.0), atol=1e-9)
    assert np.all(s.pa > 0) and np.all(s.pb > 0)


def test_perturbed_rig_is_deterministic_and_within_its_spreads(rig):
    a, b, c = perturb_rig(rig, 11), perturb_rig(rig, 11), perturb_rig(rig, 12)
    assert a.rig == b.rig and np.array_equal(a.inertia_scale, b.inertia_scale)
    assert a.rig != c.rig
    for ja, jn in zip(a.rig.joints, rig.joints):
        assert 0.9 <= ja.link.mass / jn.link.mass <= 1.1
        assert 0.7 <= ja.friction.coulomb / jn.friction.coulomb <= 1.3
        assert 0.9 <= ja.valve.rated_flow / jn.valve.rated_flow <= 1.1
    assert 0.8 <= a.rig.hydraulics.bulk_modulus / rig.hydraulics.bulk_modulus <= 1.2
    assert np.all((a.inertia_scale >= 0.9) & (a.inertia_scale <= 1.1))
    assert not np.allclose([j.link.mass for j in a.rig.joints], [j.link.mass for j in rig.joints])


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 10_000), load=st.floats(0.0, 10.0))
def test_random_commands_keep_the_plant_finite_and_pressures_non_negative(rig, seed, load):
    rng = np.random.default_rng(seed)
    plant = Plant(perturb_rig(rig, seed % 50), load_mass=load, q0=np.array([0.0, 0.4, -0.9, 0.1]))
    for _ in range(20):  # 0.5 s of random valve commands held for 25 ms each
        plant.step(rng.uniform(-10, 10, 4), 0.025)
        s = plant.state
        assert np.all(np.isfinite(s.q)) and np.all(np.isfinite(s.qd))
        assert np.all(s.pa >= 0) and np.all(s.pb >= 0) and 0 <= s.ps <= 9.5e6
