"""``hydrolog rig``: rig description tools."""

from __future__ import annotations

import click

from hydrolog.cli.common import rig_option_value
from hydrolog.cli.options import check_output, load_mass_option, output_option


@click.group()
def rig():
    """Rig description tools."""


@rig.command("urdf")
@click.argument("rig_file", metavar="RIG")
@load_mass_option("Payload at the load point, kg.", default=0.0)
@output_option("Write here instead of stdout.", kind="file", metavar="FILE")
def urdf(rig_file, load_mass, output):
    """Write a URDF of RIG (a rig file or a name in recipes/rigs) that Pinocchio, RViz and
    Foxglove load; its inverse dynamics equals hydrolog's without friction."""
    from hydrolog.cli.options import check_payload
    from hydrolog.model.urdf import rig_urdf

    rig_obj = rig_option_value(rig_file)
    check_payload(rig_obj, load_mass)
    check_output(output, [rig_file], kind="file")
    text = rig_urdf(rig_obj, load_mass)
    if output:
        from hydrolog.io.atomic import write_text_atomic

        write_text_atomic(output, text)
    else:
        click.echo(text, nl=False)
