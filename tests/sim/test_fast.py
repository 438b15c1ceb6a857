"""The plant's one substep (hydrolog.sim.fast): its rigid body equals the dynamics kernel, and
the compiled path (numba) gives the same numbers as the same source run as plain Python."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hydrolog.compiled import HAVE_NUMBA
from hydrolog.model.kernel import Kernel, MassProperties, combine
from hydrolog.sim import fast
from hydrolog.sim.perturb import perturb_rig
from hydrolog.sim.plant import Plant

vec = lambda lo, hi: st.lists(st.floats(lo, hi), min_size=4, max_size=4).map(np.array)  # noqa: E731


@pytest.fixture(scope="module")
def plant(rig):
    return Plant(perturb_rig(rig, 5), load_mass=3.0, payload_radius=0.04)


@settings(max_examples=80, deadline=None)
@given(q=vec(-2.0, 2.0), qd=vec(-2.0, 2.0))
def test_substep_rigid_body_equals_the_kernel(plant, q, qd):
    """M(q) and C(q, qd) qd + G(q) of the substep against the batched kernel with the same
    per-body mass properties (perturbed inertias, a spherical payload)."""
    rig = plant.rig
    props = MassProperties.rods(rig.arm.geom, [j.link.mass for j in rig.joints],
                                [j.link.radius for j in rig.joints], plant.physical.inertia_scale,
                                3.0, 0.04)
    kern = Kernel(rig.arm.geom, rig.gravity, props.ka, props.kp)
    M_b, _, _ = kern.matrices(q, qd)
    M = combine(props.m, M_b)[0]
    h = combine(props.m, kern.columns(q, qd, np.zeros(4)))[0]
    J1, x00, x01, x02, x11, x12, x22, *hh = fast.rigid_body(fast.pack_bodies(plant.bodies), *q, *qd)
    np.testing.assert_allclose(J1, M[0, 0], rtol=1e-13)
    np.testing.assert_allclose([[x00, x01, x02], [x01, x11, x12], [x02, x12, x22]], M[1:, 1:],
                               rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(M[0, 1:], 0.0, atol=1e-13)  # the slew joint decouples
    np.testing.assert_allclose(hh, h, rtol=1e-11, atol=1e-11)


def test_friction_and_geometry_are_the_models(rig, plant):
    """The substep's moment arm is ActuatorSet's (one geometry)."""
    p = plant.params
    for q in np.random.default_rng(0).uniform(-1.0, 1.0, (20, 4)):
        mu, x = fast._geometry(q[1], p.rotary[1], p.phi0[1], p.ab[1], p.ab2[1], p.two_ab[1], p.lever[1],
                               p.x_rot0[1], p.l_retracted[1])
        assert mu == pytest.approx(p.actuators.mu(q)[1], rel=1e-15)
        assert x == pytest.approx(p.actuators.piston_position(q)[1], rel=1e-15, abs=1e-16)


_RUN = """
import json, sys
import numpy as np
from hydrolog.compiled import HAVE_NUMBA
from hydrolog.rig import load_rig
from hydrolog.sim.perturb import perturb_rig
from hydrolog.sim.plant import Plant
out = {"numba": HAVE_NUMBA}
for ideal in (False, True):
    plant = Plant(perturb_rig(load_rig("lab4dof"), 5), load_mass=3.0, ideal=ideal,
                  q0=np.array([0.0, 0.4, -0.9, 0.1]))
    for k in range(20):
        plant.step(4.0 * np.sin(2 * np.pi * 0.8 * k * 0.025 + np.arange(4)), 0.025)
    s = plant.state
    out[str(ideal)] = [*s.q, *s.qd, *s.pa, *s.pb, s.ps, plant.diag.max_draw, plant.diag.min_ps,
                       *plant.diag.min_stop_margin]
from hydrolog.sim import simulate
out["pid"] = simulate("paper_p2p", controller="pid", duration=1.0).frame.to_numpy(float).tolist()
print(json.dumps(out))
"""


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba not installed: only the plain path exists")
def test_compiled_substep_equals_plain_python(python_json):
    """Half a second of motion, stribeck and ideal, and a second of PID in closed loop with
    sensor noise: numba's compiled substep, sensors and PID step against the same source with
    numba blocked (the fallback of a plain install without it)."""
    plain, compiled = python_json(_RUN, block_numba=True), python_json(_RUN)
    assert plain["numba"] is False and compiled["numba"] is True
    for ideal in ("False", "True"):
        np.testing.assert_allclose(compiled[ideal], plain[ideal], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(compiled["pid"], plain["pid"], rtol=1e-9, atol=1e-9)
