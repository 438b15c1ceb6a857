"""benchmarks/loop_modes.py: the linearized one-sample map of C2's loop predicts what the loop
itself does with a small perturbation, and its modes are those of that map."""

import importlib.util
import sys
from pathlib import Path

import numpy as np

from hydrolog.control.diarc import load_diarc_config
from hydrolog.rig import load_rig

_DIR = Path(__file__).resolve().parents[2] / "benchmarks"
sys.path.insert(0, str(_DIR))  # loop_modes imports joint_terms and rig_draw beside it
_spec = importlib.util.spec_from_file_location("loop_modes", _DIR / "loop_modes.py")
loop_modes = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(loop_modes)


def test_the_jacobian_predicts_the_loop_and_its_modes():
    rig = load_rig("bench4dof")
    cfg = load_diarc_config().with_derived(rig)
    q = np.array([0.1, 0.5, -1.0, 0.2])
    plant, ctrl, qref = loop_modes.loop(rig, cfg, q, 5.0)
    Ts = rig.sample_time
    J = loop_modes.jacobian(plant, ctrl, qref, Ts)
    steps = loop_modes._STEPS
    x0, t0, tl = loop_modes.state(plant, ctrl), plant.state.t, ctrl.t_last
    d = 20.0 * np.random.default_rng(0).standard_normal(len(x0))  # in units of the steps
    ends = []
    for x in (x0, x0 + d * steps):
        loop_modes.set_state(plant, ctrl, x, t0, tl)
        for k in range(5):
            loop_modes.sample_step(plant, ctrl, qref + loop_modes.RAMP * k * Ts, Ts)
        ends.append(loop_modes.state(plant, ctrl))
    got = (ends[1] - ends[0]) / steps
    want = np.linalg.matrix_power(J, 5) @ d  # the map is nearly time-invariant over 5 samples of a ramp
    big = np.abs(want) > 1e-3 * np.abs(want).max()
    np.testing.assert_allclose(got[big], want[big], rtol=0.05, atol=1e-3 * np.abs(want).max())
    wn, zeta, joint, osc = loop_modes.modes(J, Ts)
    z = np.linalg.eigvals(J)
    np.testing.assert_allclose(np.sort(np.abs(np.log(z.astype(complex)) / Ts)), np.sort(wn))
    assert osc.any() and set(joint[osc]) <= {0, 1, 2, 3}
    assert np.all(np.abs(z) < 1.0 + 1e-2)  # bench4dof's loop is stable at this pose (but for the pressure level)
