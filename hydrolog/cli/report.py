"""``hydrolog report INPUT... -o DIR``: report.md, a self-contained report.html, summary.json, PNGs."""

from __future__ import annotations

import click

from hydrolog.cli.options import (check_output, controller_option, json_option, map_option, output_option,
                                  rig_option)


@click.command()
@click.argument("inputs", nargs=-1, required=True, type=click.Path(), metavar="INPUT...")
@output_option("Report folder (created if missing).", required=True, kind="folder")
@rig_option()
@controller_option(from_log=True)
@map_option()
@click.option("--title", default=None, help="Report title.")
@json_option("Print the summary rows as JSON.")
def report(inputs, out_dir, rig_file, controller, channel_map, title, as_json):
    """Report on logs (estimated and replayed here) or traces (from estimate/replay -o);
    INPUT may be files, folders or patterns, and files that are no log (.meta.json
    sidecars, scripts) are skipped and listed.  The report holds
    tracking per joint (Table 2 form), payload estimation per segment (Table 3 form), and
    plots of tracking errors, load point, payload, parameters, pressures, valve commands and
    excitation, in DIR/report.md, DIR/report.html (opens offline), DIR/summary.json."""
    import json

    from hydrolog.cli.common import echo_json
    from hydrolog.report.runs import report_runs

    check_output(out_dir, [*inputs, rig_file, channel_map], kind="folder",
                 writes=("report.md", "report.html", "summary.json"))
    files = report_runs(inputs, out_dir, rig=rig_file, controller=controller, channel_map=channel_map,
                        title=title)
    if as_json:
        echo_json(json.loads(files.summary.read_text())["rows"])
        return
    for item in json.loads(files.summary.read_text()).get("skipped", []):
        click.echo(f"skipped {item['path']}: {item['reason']}")
    click.echo(f"wrote {files.markdown}, {files.html}, {files.summary} and {len(files.pngs)} PNGs")
