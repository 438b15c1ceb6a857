"""``hydrolog convert LOG -o OUT``: any readable log into any format with a writer."""

from __future__ import annotations

import click

from hydrolog.cli.options import check_output, json_option, map_option, output_option

FORMATS = ["csv", "mcap", "bag", "ros2", "ros2-mcap", "ros2-sqlite3", "mat", "candump", "asc", "blf",
           "trc"]


@click.command()
@click.argument("log", type=click.Path(exists=False))
@output_option("Output path; its suffix picks the format (.csv .mcap .bag .mat .log .asc .blf "
               ".trc; no suffix: a ROS 2 bag folder).", required=True)
@map_option("Channel map for reading LOG: a file or a name in recipes/maps.")
@click.option("--format", "fmt", type=click.Choice(FORMATS),
              help="Output format when the suffix does not say (e.g. ros2-sqlite3).")
@json_option("Print what was written as JSON.")
def convert(log, output, channel_map, fmt, as_json):
    """Read LOG (any supported format) and write it as OUT.  Formats that cannot carry a column
    (CAN carries only the DBC's signals) say which columns were left out."""
    from hydrolog.cli.common import echo_json
    from hydrolog.cli.progress import working
    from hydrolog.io.convert import convert_log

    check_output(output, [log, channel_map], format=fmt)
    with working(f"convert {log}", quiet=as_json):
        res = convert_log(log, output, channel_map=channel_map, format=fmt)
    s = res.stats
    if as_json:
        echo_json(res.to_dict())
    else:
        click.echo(f"wrote {s['output']} ({s['format']}): {s['rows']} rows, "
                   f"{len(res.columns)} columns, {s['duration_s']:.3f} s")
        if res.dropped:
            click.echo(f"  not carried by {s['format']}: {', '.join(res.dropped)}")
        for i in res.issues:
            click.echo(f"  read issue: {i}")
    for w in res.warnings:
        click.echo(f"Warning: {w}", err=True)
