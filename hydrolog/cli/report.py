"""``hydrolog report INPUT... -o DIR``: report.md, a self-contained report.html, summary.json, PNGs."""

from __future__ import annotations

import click


@click.command()
@click.argument("inputs", nargs=-1, required=True, type=click.Path(), metavar="INPUT...")
@click.option("-o", "--output", "out_dir", required=True, type=click.Path(file_okay=False),
              help="Report folder (created if missing).")
@click.option("--rig", "rig_file", default="lab4dof", show_default=True, help="Rig file or recipe name.")
@click.option("--controller", default=None,
              help="Controller replayed over logs (default: the one the log names, else diarc).")
@click.option("--map", "channel_map", default=None, help="Channel map for non-canonical logs.")
@click.option("--title", default=None, help="Report title.")
@click.option("--json", "as_json", is_flag=True, help="Print the summary rows as JSON.")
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

    files = report_runs(inputs, out_dir, rig=rig_file, controller=controller, channel_map=channel_map,
                        title=title)
    if as_json:
        echo_json(json.loads(files.summary.read_text())["rows"])
        return
    for item in json.loads(files.summary.read_text()).get("skipped", []):
        click.echo(f"skipped {item['path']}: {item['reason']}")
    click.echo(f"wrote {files.markdown}, {files.html}, {files.summary} and {len(files.pngs)} PNGs")
