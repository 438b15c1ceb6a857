"""Live-mode settings: frozen dataclasses read from ``recipes/live/*.toml`` in one place.

What a live loop needs beyond the rig file (sample time, ``u_max``, joint limits and the
sensors' full scale come from :class:`hydrolog.rig.Rig`): the watchdog, the command rate
limit (the rig file has none), the range margins, the DBC to speak.  CLI flags override
these with :func:`dataclasses.replace`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from hydrolog.errors import ConfigError
from hydrolog.recipes import find, read_toml
from hydrolog.rig import build_dataclass


@dataclass(frozen=True)
class SafetyConfig:
    """Safety limits of the live loop (all stop it with every valve at 0 V).

    watchdog_periods : int, periods without a complete sample before the watchdog trips
    startup_timeout : float, s to wait for the first complete sample (nothing is sent before it)
    lockstep_timeout : float, s of wall time the watchdog waits in lock-step mode
    overrun_factor : float, decode + step + encode longer than this many periods trips it
    rate_limit : float, V/s, slew limit of the valve command
    angle_margin : float, rad, tolerated excursion beyond the rig's joint limits
    pressure_margin : float, fraction of the pressure sensors' full scale
    """

    watchdog_periods: int = 4
    startup_timeout: float = 5.0
    lockstep_timeout: float = 1.0
    overrun_factor: float = 1.0
    rate_limit: float = 400.0
    angle_margin: float = 0.05
    pressure_margin: float = 0.01


@dataclass(frozen=True)
class EmulatorConfig:
    """command_timeout : float, s of wall time the lock-step emulator waits for a command."""

    command_timeout: float = 2.0


@dataclass(frozen=True)
class LiveConfig:
    """All live-mode settings.

    dbc : str, a DBC path or a name in ``recipes/dbc``
    status_every : float, s of wall time between status lines
    """

    dbc: str = "lab4dof"
    status_every: float = 0.5
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    emulator: EmulatorConfig = field(default_factory=EmulatorConfig)
    source: str = ""


def validate_config(cfg: LiveConfig, path: str) -> LiveConfig:
    """Check the values of ``cfg`` (after CLI overrides too); raises ConfigError naming the key."""
    s = cfg.safety
    if s.watchdog_periods < 1:
        raise ConfigError(f"{path}: 'safety.watchdog_periods' must be >= 1, got {s.watchdog_periods}")
    for name in ("startup_timeout", "lockstep_timeout", "overrun_factor", "rate_limit"):
        if getattr(s, name) <= 0:
            raise ConfigError(f"{path}: 'safety.{name}' must be positive, got {getattr(s, name)}")
    if s.angle_margin < 0:
        raise ConfigError(f"{path}: 'safety.angle_margin' must be >= 0, got {s.angle_margin}")
    if not 0 <= s.pressure_margin < 0.5:
        raise ConfigError(f"{path}: 'safety.pressure_margin' must be in [0, 0.5), got {s.pressure_margin}")
    if cfg.emulator.command_timeout <= 0:
        raise ConfigError(f"{path}: 'emulator.command_timeout' must be positive")
    if cfg.status_every <= 0:
        raise ConfigError(f"{path}: 'status_every' must be positive")
    return cfg


def load_live_config(path: str | Path | None = None) -> LiveConfig:
    """Read live settings.

    Parameters
    ----------
    path : str, Path or None
        A TOML file, a name in ``recipes/live`` (``"default"``), or None for the default.

    Raises
    ------
    ConfigError
        Missing file, bad TOML, unknown key or bad value (the message names the key).
    """
    data, p = read_toml("default" if path is None else path, "live", "live settings file")
    data = dict(data)
    data.setdefault("source", str(p))
    return validate_config(build_dataclass(LiveConfig, data, "", str(p)), str(p))


def dbc_path(name_or_path: str | Path) -> Path:
    """Resolve a DBC given as a path or as a name in ``recipes/dbc`` (``"lab4dof"``)."""
    p = Path(name_or_path)
    if p.exists():
        return p
    return find(name_or_path, "dbc", "DBC file")
