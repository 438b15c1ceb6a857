"""A DIARC gains file (``hydrolog tune -o FILE``, or any diarc.toml) chosen for one rig.

``hydrolog tune`` writes ``rig = "NAME"`` at the top of the file it writes: the rig file the set
was derived from.  A file for another machine would put that machine's gains (its inertias,
valves, oil stiffness) on this one, so it is refused unless asked for (``force``); a file that
names no rig is meant for any rig (docs/tuning.md, "Which set a rig gets").
"""

from __future__ import annotations

from pathlib import Path

from hydrolog.control.diarc import load_diarc_config
from hydrolog.errors import ConfigError

#: the controllers a DIARC gains file configures (C2 and C3 share their gains, section 4)
GAINS_CONTROLLERS = ("diarc", "diarc-noload")


def gains_file_options(path, rig, controller: str = "diarc", force: bool = False) -> dict:
    """The controller options (``make_controller(controller, rig, **options)``) that run ``rig``
    with the gain set of the file ``path``, as it stands.

    Parameters
    ----------
    path : a diarc.toml (``hydrolog tune -o``);  rig : hydrolog.rig.Rig the controller runs on
    controller : ``diarc`` or ``diarc-noload``;  force : take a file written for another rig

    Returns
    -------
    dict : ``{"config": path, "gains": the file's gain set}`` (the set is named, so a file written
        for another rig is not replaced by the set derived for this one)

    Raises
    ------
    ConfigError : the controller takes no DIARC gains (``pid``), the file is not a DIARC gains
        file, or it names another rig (its ``rig``) and ``force`` is not set
    """
    if controller not in GAINS_CONTROLLERS:
        raise ConfigError(f"{path}: a DIARC gains file configures {' and '.join(GAINS_CONTROLLERS)}, "
                          f"not '{controller}'")
    cfg = load_diarc_config(Path(path))
    if cfg.rig and cfg.rig != rig.name and not force:
        raise ConfigError(f"{path}: gains written for rig '{cfg.rig}', not for rig '{rig.name}' "
                          f"({rig.source or 'rig file'}); derive this rig's with `hydrolog tune`, "
                          "or take them anyway with --force-gains")
    return {"config": str(path), "gains": cfg.gain_set}
