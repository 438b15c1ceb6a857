"""The CLI's shared options, declared once, and the checks every flag goes through.

A command takes an option by decorating itself with the factory here (``@rig_option()``,
``@controller_option()``, ``@output_option(...)``), so that a flag has one name, one default,
one type and one check across every command (docs/cli.md).  Numbers are finite and in range
(:class:`Finite`), seeds are non-negative, payloads stay within the rig's ``payload_max``
(:func:`check_payload`); a bad value is a click usage error (exit 2) naming the flag.

Only click and the controllers' names are imported at module level: ``hydrolog --help`` stays light.
"""

from __future__ import annotations

import math

import click

from hydrolog.control.base import CONTROLLERS, DEFAULT_CONTROLLER
#: the one default rig (recipes/rigs/lab4dof.toml)
DEFAULT_RIG = "lab4dof"
#: the longest run a duration flag accepts, s (a year); memory bounds it further
#: (:func:`hydrolog.sim.budget.check_fits`)
MAX_DURATION_S = 3.2e7


class Finite(click.ParamType):
    """A float that is finite (no nan, no inf) and within ``[lo, hi]`` (``lo`` excluded when
    ``lo_open``); ``unit`` names the unit in the error message."""

    name = "float"

    def __init__(self, lo: float | None = None, hi: float | None = None, lo_open: bool = False,
                 unit: str = ""):
        self.lo, self.hi, self.lo_open, self.unit = lo, hi, lo_open, unit

    def convert(self, value, param, ctx):
        if isinstance(value, float) and math.isfinite(value):
            x = value
        else:
            try:
                x = float(value)
            except (TypeError, ValueError):
                self.fail(f"{value!r} is not a number", param, ctx)
            if not math.isfinite(x):
                self.fail(f"{value!r} is not a finite number", param, ctx)
        u = f" {self.unit}" if self.unit else ""
        if self.lo is not None and (x <= self.lo if self.lo_open else x < self.lo):
            self.fail(f"{x:g}{u} must be {'>' if self.lo_open else '>='} {self.lo:g}{u}", param, ctx)
        if self.hi is not None and x > self.hi:
            self.fail(f"{x:g}{u} must be <= {self.hi:g}{u}", param, ctx)
        return x

    def __repr__(self):
        return f"Finite({self.lo}, {self.hi})"


class ControllerChoice(click.Choice):
    """The names in :data:`hydrolog.control.base.CONTROLLERS`, read when the flag is parsed
    (a controller registered there is a valid ``--controller``)."""

    def __init__(self):
        super().__init__(list(CONTROLLERS))

    @property
    def choices(self):
        return tuple(CONTROLLERS)

    @choices.setter
    def choices(self, value):  # click.Choice.__init__ sets it; the registry is the truth
        pass


#: a seed: numpy's generators take any non-negative integer
SEED = click.IntRange(min=0)
#: a duration in seconds: positive, finite, at most MAX_DURATION_S
DURATION = Finite(0.0, MAX_DURATION_S, lo_open=True, unit="s")
#: a payload mass in kg (the rig's payload_max is checked by check_payload)
MASS = Finite(0.0, unit="kg")


# ------------------------------------------------------------------ option factories


def rig_option(help: str = "Rig file or name in recipes/rigs; a calibrated one from `hydrolog calibrate`.",
               *names: str, dest: str = "rig_file"):
    """``--rig RIG`` (default lab4dof)."""
    return click.option(*(names or ("--rig",)), dest, default=DEFAULT_RIG, show_default=True, metavar="RIG",
                        help=help)


def map_option(help: str = "Channel map: a file or a name in recipes/maps (default: the format's)."):
    """``--map MAP`` -> ``channel_map``."""
    return click.option("--map", "channel_map", default=None, metavar="MAP", help=help)


def controller_option(from_log: bool = False):
    """``--controller pid|diarc|diarc-noload``.  With ``from_log`` (commands over recorded
    logs) the default is the controller the log names, else DEFAULT_CONTROLLER; otherwise it
    is DEFAULT_CONTROLLER."""
    if from_log:
        return click.option("--controller", type=ControllerChoice(), default=None,
                            help=f"Controller replayed over each log (default: the one the log names, "
                                 f"else {DEFAULT_CONTROLLER}).")
    return click.option("--controller", type=ControllerChoice(), default=DEFAULT_CONTROLLER,
                        show_default=True, help="Controller driving the valves.")


def gains_options(f):
    """``--gains FILE`` (a DIARC gains file, ``hydrolog tune -o``) -> ``gains_file``, and
    ``--force-gains`` -> ``force_gains`` (take a file written for another rig).  Turned into
    controller options by :func:`gains_controller_options`."""
    f = click.option("--force-gains", "force_gains", is_flag=True,
                     help="Use --gains FILE even though it names another rig (its `rig = ...`).")(f)
    return click.option("--gains", "gains_file", default=None, metavar="FILE", type=click.Path(dir_okay=False),
                        help="DIARC gains file from `hydrolog tune -o` (C2 and C3; default: the rig's "
                             "own set, derived from the rig file where none was hand-tuned).")(f)


def gains_controller_options(gains_file, rig, controller: str, force: bool = False) -> dict:
    """The controller options of ``--gains FILE`` for ``rig`` ({} without it); a file for another
    rig, or ``--gains`` with ``pid``, is a ConfigError (one Error line, exit 1)."""
    if gains_file is None:
        if force:
            raise click.UsageError("--force-gains needs --gains FILE")
        return {}
    from hydrolog.control.gainsfile import gains_file_options

    return gains_file_options(gains_file, rig, controller, force)


def output_option(help: str, required: bool = False, kind: str = "log", metavar: str | None = None):
    """``-o/--output``: a log (-> ``output``; a ROS 2 bag is a folder), one plain file
    (``kind="file"`` -> ``output``) or a folder the command fills (``kind="folder"`` ->
    ``out_dir``).  Checked against the inputs and for writability by :func:`check_output`
    before any work."""
    if kind == "folder":
        return click.option("-o", "--output", "out_dir", required=required, metavar=metavar or "DIR",
                            type=click.Path(file_okay=False), help=help)
    return click.option("-o", "--output", "output", required=required, metavar=metavar or "OUT",
                        type=click.Path(dir_okay=kind == "log"), help=help)


def json_option(help: str = "Print the figures as one JSON object."):
    """``--json`` -> ``as_json``."""
    return click.option("--json", "as_json", is_flag=True, help=help)


def seed_option(help: str = "Sensor noise, dropouts and jitter (a non-negative integer)."):
    """``--seed N`` (default 0)."""
    return click.option("--seed", type=SEED, default=0, show_default=True, metavar="N", help=help)


def rig_seed_option(help: str = "Physical rig draw (default: the lab's rig)."):
    """``--rig-seed N`` (default None: the lab's rig)."""
    return click.option("--rig-seed", type=SEED, default=None, metavar="N", help=help)


def duration_option(help: str = "Simulated seconds (default: the scenario's)."):
    """``--duration S``: positive and finite."""
    return click.option("--duration", type=DURATION, default=None, metavar="S", help=help)


def load_mass_option(help: str = "A constant payload, kg (overrides the scenario's).", default=None):
    """``--load-mass KG``: finite, >= 0 (the rig's payload_max: :func:`check_payload`)."""
    return click.option("--load-mass", type=MASS, default=default, show_default=default is not None,
                        metavar="KG", help=help)


def load_options(prefix: str = ""):
    """``--load-mass KG`` and ``--load-schedule T:KG,...`` (checked against the rig by
    :func:`check_payload`)."""
    def deco(f):
        f = click.option("--load-schedule", default=None, metavar="T:KG,...",
                         help=prefix + 'Payload over time, e.g. "0:0,60:2.5" (overrides the scenario\'s).')(f)
        return load_mass_option(prefix + "A constant payload, kg (overrides the scenario's).")(f)
    return deco


def fail_if_option(help: str):
    """``--fail-if EXPR`` (repeatable)."""
    return click.option("--fail-if", "fail_if", multiple=True, metavar="EXPR", help=help)


def jobs_option(default: int = 1, help: str = "Parallel worker processes."):
    """``-j/--jobs N``: 1 to 256."""
    return click.option("-j", "--jobs", type=click.IntRange(1, 256), default=default, show_default=True,
                        help=help)


def bus_options(f):
    """``--interface``, ``--channel``, ``--bitrate``, ``--dbc``, ``--settings``: the CAN bus of
    ``live`` and ``sim-rig``."""
    for opt in reversed([
        click.option("--interface", default="virtual", show_default=True,
                     help="python-can interface: socketcan, pcan, kvaser, vector, virtual, udp_multicast, ..."),
        click.option("--channel", default=None, help="Bus channel: can0, PCAN_USBBUS1, any name on the virtual bus."),
        click.option("--bitrate", type=click.IntRange(1, 10_000_000), default=None,
                     help="Bit rate, bit/s, for interfaces that set it."),
        click.option("--dbc", default=None, help="DBC of the rig's frames (path or recipes/dbc name; default lab4dof)."),
        click.option("--settings", default=None, help="Live settings TOML (default recipes/live/default.toml)."),
    ]):
        f = opt(f)
    return f


# ------------------------------------------------------------------ checks a command runs


def check_payload(rig, load_mass=None, load_schedule=None) -> None:
    """Refuse a payload outside ``[0, rig.payload_max]``: a ConfigError naming the flag and the
    rig (exit 1: the flag is well-formed, the rig cannot carry it); both flags at once is a
    usage error.

    load_mass : kg or None;  load_schedule : "T:KG,..." or None
    """
    from hydrolog.errors import ConfigError

    if load_mass is not None and load_schedule is not None:
        raise click.UsageError("give --load-mass or --load-schedule, not both")
    checks = []
    if load_mass is not None:
        checks.append(("--load-mass", [load_mass]))
    if load_schedule is not None:
        from hydrolog.sim.scenario import parse_schedule

        pairs = parse_schedule(load_schedule).pairs()
        if not all(math.isfinite(t) and math.isfinite(m) for t, m in pairs):
            raise ConfigError(f"--load-schedule '{load_schedule}': times and masses must be finite numbers")
        checks.append(("--load-schedule", [m for _, m in pairs]))
    for flag, masses in checks:
        worst = max(masses)
        if worst > rig.payload_max:
            raise ConfigError(f"{flag} {worst:g} kg is above the rig's payload_max of {rig.payload_max:g} kg "
                              f"(rig {rig.source or rig.name})")


def check_output(output, inputs=(), *, kind: str = "log", format: str | None = None, flag: str = "-o",
                 writes=()):
    """Before any work: refuse an output that would replace an input, or that cannot be
    written (:func:`hydrolog.io.outputs.check_output`); None passes."""
    if output is None:
        return
    from hydrolog.io.outputs import check_output as check

    check(output, inputs, kind=kind, format=format, flag=flag, writes=writes)
