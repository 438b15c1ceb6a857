"""``hydrolog rig``: rig description tools."""

from __future__ import annotations

import click

from hydrolog.cli.common import rig_option_value, write_text_atomic


@click.group()
def rig():
    """Rig description tools."""


@rig.command("urdf")
@click.argument("rig_file", metavar="RIG")
@click.option("--load-mass", type=float, default=0.0, show_default=True,
              help="Payload at the load point, kg.")
@click.option("-o", "--output", type=click.Path(dir_okay=False), help="Write here instead of stdout.")
def urdf(rig_file, load_mass, output):
    """Write a URDF of RIG (a rig file or a name in recipes/rigs) that Pinocchio, RViz and
    Foxglove load; its inverse dynamics equals hydrolog's without friction."""
    from hydrolog.errors import ConfigError
    from hydrolog.model.urdf import rig_urdf

    if load_mass < 0:
        raise ConfigError(f"--load-mass must be >= 0, got {load_mass}")
    text = rig_urdf(rig_option_value(rig_file), load_mass)
    if output:
        write_text_atomic(output, text)
    else:
        click.echo(text, nl=False)
