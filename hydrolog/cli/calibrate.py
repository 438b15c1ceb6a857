"""``hydrolog calibrate``: link masses, friction and offsets from an empty-arm log -> rig file."""

from __future__ import annotations

import click

from hydrolog.cli.options import check_output, json_option, map_option, output_option, rig_option


@click.command()
@click.argument("log_file", metavar="LOG", type=click.Path(dir_okay=True))
@rig_option("Rig file or name to start from.")
@map_option()
@click.option("--config", "config_file", default=None, metavar="TOML", help="Estimator settings (filters, weights).")
@output_option("Rig file to write; `hydrolog estimate --rig RIG_OUT.toml` takes it.", required=True,
               kind="file", metavar="RIG_OUT.toml")
@click.option("--offsets/--no-offsets", default=False, show_default=True,
              help="Also identify constant torque offsets (nearly collinear with gravity over P2P motion).")
@json_option("Print the identified values as JSON.")
def calibrate(log_file, rig_file, channel_map, config_file, output, offsets, as_json):
    """Identify link masses, friction and torque offsets from an empty-arm LOG (no payload)
    by batch least squares on the estimator's filtered regressors, and write a rig file."""
    import datetime

    from hydrolog.cli.common import dumps, rig_option_value
    from hydrolog.io.atomic import write_text_atomic
    from hydrolog.estimation import load_estimator_config
    from hydrolog.estimation.batch import calibrate as identify
    from hydrolog.io import read_log
    from hydrolog.rig import rig_to_toml

    check_output(output, [log_file, rig_file, channel_map, config_file], kind="file")
    log = read_log(log_file, channel_map)
    rig = rig_option_value(rig_file)
    rig_out, rep = identify(log, rig, load_estimator_config(config_file), offsets=offsets)
    rms = ", ".join(f"{v:.2f}" for v in rep["residual_rms_Nm"])
    header = (f"Calibrated by `hydrolog calibrate` on {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC\n"
              f"from the empty-arm log {log_file} ({rep['samples']} samples), starting from rig "
              f"{rig.source or rig.name}.\n"
              f"Identified (batch LS on the filtered regressors, m_t = 0): link masses, Coulomb and "
              f"viscous friction{', torque offsets' if offsets else ''}.\nEverything else is copied from the starting rig. "
              f"Residual RMS per joint: {rms} N m.")
    write_text_atomic(output, rig_to_toml(rig_out, header))
    if as_json:
        click.echo(dumps({**rep, "output": str(output)}))
    else:
        click.echo(f"{output}: calibrated from {log_file} ({rep['samples']} samples)")
        for k, v in rep["identified"].items():
            flag = "   at its bound: this log does not tell it" if k in rep["at_bound"] else ""
            click.echo(f"  {k:6s} {v:10.3f}   (was {rep['nominal'][k]:.3f}){flag}")
        click.echo(f"  residual RMS per joint: {rms} N m")
