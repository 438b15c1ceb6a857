"""Online payload-mass estimation (paper eq. 30-38): filters, RLS, detection, batch LS.

``PayloadEstimator(rig, config)`` takes one sample at a time; ``estimate_log(log, rig)``
runs it over a log and computes the docs/design.md figures.
"""

from hydrolog.estimation.config import EstimatorConfig, load_estimator_config
from hydrolog.estimation.estimator import (EstimationResult, EstimatorStep, PayloadEstimator,
                                           estimate_log)

__all__ = ["EstimatorConfig", "load_estimator_config", "PayloadEstimator", "EstimatorStep",
           "EstimationResult", "estimate_log"]
