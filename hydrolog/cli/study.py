"""``hydrolog study``: run a paper experiment from recipes/studies/*.toml."""

from __future__ import annotations

import click

from hydrolog.cli.options import check_output, jobs_option, json_option, output_option


@click.command()
@click.argument("recipe", metavar="RECIPE")
@output_option("Folder for the markdown, HTML and JSON results and the figures (created).", required=True,
               kind="folder")
@jobs_option(2, "Parallel processes for the simulated runs.")
@json_option("Print the study's acceptance figures as JSON.")
def study(recipe, out_dir, jobs, as_json):
    """Run the study RECIPE (a recipes/studies/*.toml file or its name) into a folder."""
    import sys
    from pathlib import Path

    from hydrolog.cli.common import dumps
    from hydrolog.cli.progress import Progress
    from hydrolog.studies import run_study
    from hydrolog.studies.runs import describe

    check_output(out_dir, [recipe], kind="folder")
    progress = Progress("study", tty=sys.stdout.isatty(), quiet=as_json)

    def on_run(done, total, job):
        if done == 1:
            progress.start(total)
        progress.step(describe(job), f"[{done}/{total}] run done: {describe(job)}")

    try:
        data = run_study(recipe, out_dir, jobs, on_run=on_run)
    finally:
        progress.close()
    acc = {label: d["acceptance"] for label, d in data.get("rigs", {}).items()}
    if as_json:
        click.echo(dumps({"kind": data["kind"], "output": str(out_dir), "acceptance": acc}))
        return
    md = Path(out_dir) / f"{data['kind']}.md"
    click.echo(md.read_text())
    click.echo(f"wrote {md}, {md.with_suffix('.html')} and {md.with_suffix('.json')}")
