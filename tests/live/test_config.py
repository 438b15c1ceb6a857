"""Live settings: defaults from recipes/live/default.toml, bad keys and values named."""

import pytest

from hydrolog.errors import ConfigError
from hydrolog.live.config import LiveConfig, dbc_path, load_live_config


def test_default_file_matches_the_dataclass_defaults():
    cfg = load_live_config()
    assert cfg.safety == LiveConfig().safety and cfg.emulator == LiveConfig().emulator
    assert dbc_path(cfg.dbc).name == "lab4dof.dbc"


def test_unknown_key_is_named(tmp_path):
    p = tmp_path / "x.toml"
    p.write_text("[safety]\nwatchdog_period = 3\n")
    with pytest.raises(ConfigError, match=r"unknown key 'safety.watchdog_period'"):
        load_live_config(p)


def test_bad_value_is_named(tmp_path):
    p = tmp_path / "x.toml"
    p.write_text("[safety]\nrate_limit = -1.0\n")
    with pytest.raises(ConfigError, match=r"'safety.rate_limit' must be positive"):
        load_live_config(p)


def test_missing_dbc_is_named():
    with pytest.raises(ConfigError, match="nosuchrig: no such DBC file"):
        dbc_path("nosuchrig")
