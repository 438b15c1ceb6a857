"""The one place that finds and reads recipe files (rigs, scenarios, controllers, studies...).

A recipe is given as a path, or as a bare name looked up in ``recipes/<folder>/<name>.toml``.
Every failure is a :class:`ConfigError` that names the file.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from hydrolog.errors import ConfigError

RECIPES = Path(__file__).resolve().parent.parent / "recipes"


def resolve(path_or_name, folder: str, suffix: str = ".toml") -> Path:
    """``path_or_name`` if it exists or has a suffix, else ``recipes/<folder>/<name><suffix>``."""
    p = Path(path_or_name)
    if not p.exists() and not p.suffix:
        p = RECIPES / folder / f"{path_or_name}{suffix}"
    return p


def read_toml(path_or_name, folder: str, what: str, missing_hint: str = "") -> tuple[dict[str, Any], Path]:
    """Read a TOML recipe; returns (table, resolved path).

    Raises
    ------
    ConfigError
        ``<name>: no such <what>`` (with ``missing_hint``), ``<path>: not valid TOML: ...``, or
        the operating system's error, each naming the file.
    """
    p = resolve(path_or_name, folder)
    try:
        with open(p, "rb") as fh:
            return tomllib.load(fh), p
    except FileNotFoundError:
        raise ConfigError(f"{path_or_name}: no such {what}{missing_hint}") from None
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{p}: not valid TOML: {err}") from err
    except OSError as err:
        raise ConfigError(f"{p}: {err}") from err
