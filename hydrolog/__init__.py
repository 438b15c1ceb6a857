"""hydrolog: payload mass with an honest interval, and tracking figures, from the logs of a
hydraulic manipulator (rig CSV/MAT, CAN logs, ROS bags, MCAP).

The public API, all that is promised to stay (everything else is internal)::

    import hydrolog
    log = hydrolog.read_log("run.mcap")               # any format; map= for foreign topics
    rig = hydrolog.load_rig("lab4dof")                # a rig file or a recipe name
    r = hydrolog.estimate(log, rig)                   # EstimateResult
    r.mass_kg, r.ci95_kg, r.segments, r.events, r.to_frame()

``read_log``, ``write_log``, ``load_rig``, ``estimate``, ``calibrate``, ``simulate``, ``replay``
(in :mod:`hydrolog.api`), the result types ``Log``, ``Rig``, ``EstimateResult``,
``CalibrationResult``, ``ReplayResult``, the error root ``HydrologError`` and ``__version__``.
Names are imported on first use, so ``import hydrolog`` stays light.  See docs/design.md,
"Public API".
"""

from __future__ import annotations

import importlib
import sys
import types

#: public name -> (module, attribute), imported on first access
_EXPORTS: dict[str, tuple[str, str]] = {
    "read_log": ("hydrolog.api", "read_log"),
    "write_log": ("hydrolog.api", "write_log"),
    "load_rig": ("hydrolog.api", "load_rig"),
    "estimate": ("hydrolog.api", "estimate"),
    "calibrate": ("hydrolog.api", "calibrate"),
    "simulate": ("hydrolog.api", "simulate"),
    "replay": ("hydrolog.api", "replay"),
    "Log": ("hydrolog.io.log", "Log"),
    "Rig": ("hydrolog.rig", "Rig"),
    "EstimateResult": ("hydrolog.estimation.estimator", "EstimationResult"),
    "CalibrationResult": ("hydrolog.api", "CalibrationResult"),
    "ReplayResult": ("hydrolog.replay", "ReplayResult"),
    "HydrologError": ("hydrolog.errors", "HydrologError"),
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("hydrolog")
    except PackageNotFoundError:   # a source tree run without installing
        return "0+unknown"


def __getattr__(name: str):
    if name == "__version__":
        value = _version()
    elif name in _EXPORTS:
        mod, attr = _EXPORTS[name]
        value = getattr(importlib.import_module(mod), attr)
    else:
        raise AttributeError(f"module 'hydrolog' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))


class _Package(types.ModuleType):
    """The import system binds every submodule on its package (``hydrolog.replay`` the module,
    once imported); a public name keeps its function instead."""

    def __setattr__(self, name, value):
        if name in _EXPORTS and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
