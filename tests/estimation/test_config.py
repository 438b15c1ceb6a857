"""Estimator settings: the shipped default file and the built-in defaults are one set."""

import dataclasses

import pytest

from hydrolog.errors import ConfigError
from hydrolog.estimation.config import EstimatorConfig, load_estimator_config


def test_default_file_equals_the_built_in_defaults():
    """Two sources of the same defaults drifted once (sigma, joint 1's torque scale): keep them one."""
    from_file = load_estimator_config(None)
    built_in = EstimatorConfig().validate()
    assert dataclasses.asdict(from_file) == dataclasses.asdict(built_in)


def test_bad_value_is_named(tmp_path):
    p = tmp_path / "e.toml"
    p.write_text("torque_scale = [1.0, 2.0]\n")
    with pytest.raises(ConfigError, match="torque_scale"):
        load_estimator_config(p)
