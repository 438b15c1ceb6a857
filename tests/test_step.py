"""The controllers and estimators of hydrolog satisfy the step protocols they are driven by."""

import numpy as np

from hydrolog.control import make_controller
from hydrolog.estimation import PayloadEstimator
from hydrolog.rig import load_rig
from hydrolog.step import Controller, Estimator, Sample


def test_controllers_and_estimators_satisfy_the_protocols():
    rig = load_rig("lab4dof")
    for name in ("pid", "diarc", "diarc-noload"):
        assert isinstance(make_controller(name, rig), Controller), name
    est = PayloadEstimator(rig)
    assert isinstance(est, Estimator)
    assert isinstance(make_controller("diarc", rig).estimator, Estimator)
    fixed = make_controller("diarc", rig, use_estimator=False).estimator  # the rig file's theta
    assert isinstance(fixed, Estimator)
    assert fixed.finish() is None and np.isnan(fixed.excitation)
    assert not isinstance(object(), Estimator)


def test_an_estimator_takes_samples_and_finishes():
    rig = load_rig("lab4dof")
    est = PayloadEstimator(rig)
    z = np.zeros(4)
    for k in range(3):
        est.update(Sample(t=k * rig.sample_time, q=z, pa=z + 1e6, pb=z + 1e6, qref=z))
    est.finish()
    assert np.shape(est.theta_hat) == (len(rig.arm.param_names),) and len(est.ci95) == 2
