"""The plant's one substep (hydrolog.sim.fast): its actuator geometry is the model's, and the
compiled path (numba) gives the same numbers as the same source run as plain Python.  (Its rigid
body, the kernel's one scalar form, is checked in tests/model/test_scalar.py.)"""

import inspect

import numpy as np
import pytest

from hydrolog.compiled import HAVE_NUMBA
from hydrolog.model.actuators import GEOMETRY_ARGS, cylinder_geometry
from hydrolog.sim import fast
from hydrolog.sim.perturb import perturb_rig
from hydrolog.sim.plant import Plant

@pytest.fixture(scope="module")
def plant(rig):
    return Plant(perturb_rig(rig, 5), load_mass=3.0, payload_radius=0.04)


def test_friction_and_geometry_are_the_models(rig, plant):
    """The substep's moment arm is ActuatorSet's (one geometry)."""
    p = plant.params
    for q in np.random.default_rng(0).uniform(-1.0, 1.0, (20, 4)):
        mu, x = fast._geometry(q[1], p.rotary[1], p.phi0[1], p.ab[1], p.ab2[1], p.two_ab[1], p.lever[1],
                               p.x_rot0[1], p.l_retracted[1])
        assert mu == pytest.approx(p.actuators.mu(q)[1], rel=1e-15)
        assert x == pytest.approx(p.actuators.piston_position(q)[1], rel=1e-15, abs=1e-16)


def test_packed_geometry_rows_are_the_geometry_laws_parameters(plant):
    """The compiled paths pack the actuator rows by GEOMETRY_ARGS: cylinder_geometry's own
    parameter names, in its order, and ActuatorSet.geometry_args gives exactly those."""
    assert tuple(inspect.signature(cylinder_geometry).parameters)[1:] == GEOMETRY_ARGS
    assert tuple(plant.params.actuators.geometry_args()) == GEOMETRY_ARGS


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
