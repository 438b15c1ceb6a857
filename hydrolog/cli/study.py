"""``hydrolog study``: run a paper experiment from recipes/studies/*.toml."""

from __future__ import annotations

import click


@click.command()
@click.argument("recipe", metavar="RECIPE")
@click.option("-o", "--output", "out_dir", required=True, type=click.Path(file_okay=False),
              help="Folder for the markdown, HTML and JSON results and the figures (created).")
@click.option("-j", "--jobs", default=2, show_default=True, type=click.IntRange(1, 64),
              help="Parallel processes for the simulated runs.")
@click.option("--json", "as_json", is_flag=True, help="Print the study's acceptance figures as JSON.")
def study(recipe, out_dir, jobs, as_json):
    """Run the study RECIPE (a recipes/studies/*.toml file or its name) into a folder."""
    from pathlib import Path

    import sys

    from hydrolog.cli.common import dumps
    from hydrolog.cli.progress import Progress
    from hydrolog.studies import run_study
    from hydrolog.studies.runs import describe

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
