"""The public library calls that ``hydrolog/__init__.py`` exports: thin wrappers over the modules
that do the work (:mod:`hydrolog.io`, :mod:`hydrolog.rig`, :mod:`hydrolog.estimation`,
:mod:`hydrolog.sim`, :mod:`hydrolog.replay`), taking a path or a recipe name wherever they take
a file.  Their results are the objects the CLI renders.  See docs/design.md, "Public API".
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any


def read_log(path, map=None):
    """Read a log of any supported format into the canonical :class:`hydrolog.io.Log`.

    Parameters
    ----------
    path : str or Path
        A CSV, MCAP, ROS 1 bag, ROS 2 bag folder, QUARC MAT or CAN log.
    map : str, Path, ChannelMap or None
        Channel map: a file, a recipe name (``"quarc_deg_bar"``), or None for the format's default.
    """
    from hydrolog.io import read_log as _read

    return _read(path, map)


def write_log(log, path) -> Path:
    """Write ``log`` in the format ``path``'s suffix names (``.csv``, ``.mcap``, ``.bag``, ``.mat``,
    ``.log``...; no suffix: a ROS 2 bag folder), under a temporary name renamed at the end."""
    from hydrolog.io import write_log as _write

    return _write(log, path)


def load_rig(path_or_name, recipes=None):
    """A :class:`hydrolog.rig.Rig` from a rig file or a recipe name (``"lab4dof"``).

    ``recipes`` : folders searched for the name before ``HYDROLOG_RECIPES`` and the packaged ones.
    """
    from hydrolog.recipes import resolve
    from hydrolog.rig import Rig, load_rig as _load

    if isinstance(path_or_name, Rig):
        return path_or_name
    return _load(resolve(path_or_name, "rigs", search=recipes))


def _log(log_or_path, map=None):
    from hydrolog.io import Log

    return log_or_path if isinstance(log_or_path, Log) else read_log(log_or_path, map)


def _estimator_config(config):
    from hydrolog.estimation import EstimatorConfig, load_estimator_config

    return config if isinstance(config, EstimatorConfig) else load_estimator_config(config)


def estimate(log, rig="lab4dof", config=None):
    """Run the online payload estimator over a log (what ``hydrolog estimate`` prints).

    Parameters
    ----------
    log : Log, or a path read with :func:`read_log`
    rig : Rig, rig file or recipe name
    config : EstimatorConfig, a settings file or recipe name, or None (``estimators/default``)

    Returns
    -------
    EstimateResult
        ``mass_kg``, ``ci95_kg``, ``converged_at_s``, ``segments``, ``events``, ``stats`` (the
        ``--json`` object), ``to_frame()`` (m_hat(t) with its interval), ``to_trace()``.
    """
    from hydrolog.estimation import estimate_log

    return estimate_log(_log(log), load_rig(rig), _estimator_config(config))


@dataclass(frozen=True)
class CalibrationResult:
    """What ``hydrolog calibrate`` finds on an empty-arm log.

    rig : the calibrated :class:`hydrolog.rig.Rig`;  report : the ``calibrate --json`` object
    (nominal and identified values, ``residual_rms_Nm`` per joint, ``samples``, ``at_bound``).
    """

    rig: Any
    report: dict

    @property
    def identified(self) -> dict[str, float]:
        return self.report["identified"]

    @property
    def residual_rms_Nm(self) -> list[float]:
        return self.report["residual_rms_Nm"]

    def to_toml(self, header: str = "") -> str:
        """The calibrated rig file's text."""
        from hydrolog.rig import rig_to_toml

        return rig_to_toml(self.rig, header)


def calibrate(log, rig="lab4dof", config=None, offsets: bool = False) -> CalibrationResult:
    """Identify link masses and friction (and with ``offsets`` the torque offsets), and where the
    log has the valve commands the valves' flow gains and overlap, from an empty-arm log;
    arguments as :func:`estimate`."""
    from hydrolog.estimation.calibrate import calibrate as _identify

    rig_out, rep = _identify(_log(log), load_rig(rig), _estimator_config(config), offsets=offsets)
    return CalibrationResult(rig_out, rep)


def simulate(scenario, rig="lab4dof", **options):
    """Run a scenario (a file or recipe name: ``"paper_p2p"``) in closed loop on the simulated rig
    and return its :class:`hydrolog.io.Log`.  ``options`` are :func:`hydrolog.sim.simulate`'s:
    controller, load_mass, load_schedule, duration, rig_seed, seed, ideal, ..."""
    from hydrolog.sim import simulate as _simulate

    return _simulate(scenario, rig=load_rig(rig), **options)


def replay(log, controller="diarc", rig="lab4dof", **options):
    """Open-loop replay of a log through ``controller`` (pid, diarc, diarc-noload); returns the
    :class:`hydrolog.replay.ReplayResult` (``trace``, ``ucmd``, ``tracking``, ``stats``)."""
    from hydrolog.replay import replay_log

    return replay_log(_log(log), load_rig(rig), controller=controller, **options)
