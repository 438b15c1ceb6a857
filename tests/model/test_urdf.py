"""The URDF export against Pinocchio's RNEA: an independent check of the whole dynamics."""

import numpy as np
import pytest
from click.testing import CliRunner

from hydrolog.cli.main import cli

pin = pytest.importorskip("pinocchio")


def _model(urdf_text, g):
    model = pin.buildModelFromXML(urdf_text)
    model.gravity.linear[:] = [0.0, 0.0, -g]
    return model


def test_rnea_on_exported_urdf_equals_inverse_dynamics(rig, tmp_path):
    out = tmp_path / "arm.urdf"
    res = CliRunner().invoke(cli, ["rig", "urdf", "lab4dof", "--load-mass", "3", "-o", str(out)])
    assert res.exit_code == 0, res.output
    model = _model(out.read_text(), rig.gravity)
    data = model.createData()
    rng = np.random.default_rng(2024)
    lo = np.array([j.q_min for j in rig.joints])
    hi = np.array([j.q_max for j in rig.joints])
    for _ in range(100):
        q = rng.uniform(lo, hi)
        qd, qdd = rng.uniform(-1.5, 1.5, (2, 4))
        tau_pin = pin.rnea(model, data, q, qd, qdd)
        tau = rig.arm.inverse_dynamics(q, qd, qdd, load_mass=3, friction=False)
        np.testing.assert_allclose(tau, tau_pin, rtol=1e-8, atol=1e-8 * np.abs(tau_pin).max())


def test_urdf_joint_names_limits_and_payload_mass(rig):
    from hydrolog.model.urdf import rig_urdf

    model = _model(rig_urdf(rig, 7.5), rig.gravity)
    assert list(model.names)[1:] == list(rig.joint_names)
    np.testing.assert_allclose(model.lowerPositionLimit, [j.q_min for j in rig.joints])
    total = sum(inertia.mass for inertia in model.inertias)
    assert total == pytest.approx(sum(j.link.mass for j in rig.joints) + 7.5)


def test_urdf_to_stdout_and_bad_mass():
    runner = CliRunner()
    res = runner.invoke(cli, ["rig", "urdf", "lab4dof"])
    assert res.exit_code == 0 and res.output.startswith("<?xml")
    res = runner.invoke(cli, ["rig", "urdf", "lab4dof", "--load-mass", "-1"])
    assert res.exit_code == 2 and "Invalid value for '--load-mass': -1 kg must be >= 0 kg" in res.output
