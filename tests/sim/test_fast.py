"""The float fast path of the plant equals the numpy step (plant_step, rigid_body)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hydrolog.sim.fast import FastStepper
from hydrolog.sim.perturb import perturb_rig
from hydrolog.sim.plant import Plant, PlantDiagnostics, PlantState, plant_step, rigid_body

vec = lambda lo, hi: st.lists(st.floats(lo, hi), min_size=4, max_size=4).map(np.array)  # noqa: E731


@pytest.fixture(scope="module")
def plants(rig):
    return {ideal: Plant(perturb_rig(rig, 5), load_mass=3.0, payload_radius=0.04, ideal=ideal)
            for ideal in (False, True)}


@settings(max_examples=60, deadline=None)
@given(q=vec(-1.2, 1.2), qd=vec(-1.5, 1.5))
def test_rigid_body_floats_equal_numpy(plants, q, qd):
    plant = plants[False]
    J1, Mq, h = FastStepper(plant.params, plant.bodies).rigid_body(q.tolist(), qd.tolist())
    M, h_ref = rigid_body(plant.bodies, q, qd)
    np.testing.assert_allclose(J1, M[0, 0], rtol=1e-13)
    np.testing.assert_allclose(Mq, M[1:, 1:], rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(h, h_ref, rtol=1e-11, atol=1e-11)


@settings(max_examples=60, deadline=None)
@given(ideal=st.booleans(), q=vec(-0.8, 0.8), qd=vec(-0.5, 0.5), pa=vec(0.0, 9e6), pb=vec(0.0, 9e6),
       spool=vec(-10, 10), u=vec(-10, 10), ps=st.floats(5e6, 9.5e6))
def test_one_substep_floats_equal_numpy(plants, ideal, q, qd, pa, pb, spool, u, ps):
    plant = plants[ideal]
    s = PlantState(0.0, q, qd, pa, pb, spool, ps)
    ref, _ = plant_step(plant.params, plant.bodies, s, u, 1e-3)
    st_ = [q.tolist(), qd.tolist(), pa.tolist(), pb.tolist(), spool.tolist(), ps]
    out = FastStepper(plant.params, plant.bodies).run(st_, u.tolist(), 1e-3, 1, PlantDiagnostics())
    for k, name in enumerate(("q", "qd", "pa", "pb", "spool")):
        np.testing.assert_allclose(out[k], getattr(ref, name), rtol=1e-9, atol=1e-9, err_msg=name)
    assert out[5] == pytest.approx(ref.ps, rel=1e-12)


@pytest.mark.parametrize("ideal", [False, True])
def test_a_second_of_motion_is_the_same_on_both_paths(rig, ideal):
    runs = {}
    for fast in (True, False):
        plant = Plant(perturb_rig(rig, 5), load_mass=3.0, ideal=ideal, fast=fast,
                      q0=np.array([0.0, 0.4, -0.9, 0.1]))
        for k in range(40):
            plant.step(4.0 * np.sin(2 * np.pi * 0.8 * k * 0.025 + np.arange(4)), 0.025)
        runs[fast] = plant
    a, b = runs[True], runs[False]
    np.testing.assert_allclose(a.state.q, b.state.q, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(a.state.pa, b.state.pa, rtol=1e-8)
    np.testing.assert_allclose(a.state.pb, b.state.pb, rtol=1e-8)
    assert a.diag.max_draw == pytest.approx(b.diag.max_draw, rel=1e-8)
    assert a.diag.min_ps == pytest.approx(b.diag.min_ps, rel=1e-10)
    np.testing.assert_allclose(a.diag.end_stop_time, b.diag.end_stop_time)
