"""``hydrolog batch INPUT... -o DIR``: many logs in parallel, one summary row each, for CI."""

from __future__ import annotations

import sys

import click

from hydrolog.cli.options import (Finite, check_output, controller_option, fail_if_option, jobs_option, json_option,
                                  map_option, output_option, rig_option)


def _line(item, done, total) -> str:
    """A plain progress line (no control characters) for logs and CI."""
    if item.ok:
        r = item.row
        bits = []
        if r.get("mass_kg") is not None:
            bits.append(f"mass {r['mass_kg']:.3f} kg")
        if r.get("error_pct") is not None:
            bits.append(f"error {r['error_pct']:+.2f} %")
        if r.get("verdict"):
            bits.append(f"verdict {r['verdict']}")
        if r.get("max_error_deg") is not None:
            bits.append(f"max error {r['max_error_deg']:.3f} deg")
        state = "resumed" if item.resumed else "ok"
        return f"[{done}/{total}] {state:<7} {item.path}" + (f"  ({', '.join(bits)})" if bits else "")
    return f"[{done}/{total}] FAILED  {item.error}"


class _Progress:
    """A batch's logs as :class:`hydrolog.cli.progress.Progress` items (failures kept)."""

    def __init__(self, tty: bool, quiet: bool):
        from hydrolog.cli.progress import Progress

        self.p = Progress("batch", tty, quiet)

    def start(self, paths):
        self.p.start(len(paths))

    def item(self, item, done, total):
        self.p.step(item.path, _line(item, done, total), keep=not item.ok)

    def close(self):
        self.p.close()


@click.command()
@click.argument("inputs", nargs=-1, required=True, metavar="INPUT...")
@output_option("Folder for summary.csv and summary.json (created if missing).", required=True, kind="folder")
@jobs_option()
@fail_if_option("Exit 1 when EXPR holds for any log, e.g. 'abs_error_pct>5', 'convergence_s>10', 'verdict!=ok', "
                "'max_error_deg>0.7'. Repeatable.")
@click.option("--dask", "dask_address", default=None, metavar="ADDRESS",
              help="Run on a Dask distributed scheduler (tcp://host:8786) instead of local processes; "
                   "needs the extra hydrolog[dask].")
@click.option("--dask-timeout", type=Finite(0.1, 3600.0, unit="s"), default=10.0, show_default=True,
              help="Seconds to wait for the Dask scheduler.")
@rig_option()
@controller_option(from_log=True)
@map_option()
@click.option("--restart", is_flag=True,
              help="Start afresh: ignore the rows an interrupted run left in DIR (default: resume).")
@json_option("Print summary.json's object instead of lines.")
def batch(inputs, out_dir, jobs, fail_if, dask_address, dask_timeout, rig_file, controller, channel_map,
          restart, as_json):
    """Summarise every log in INPUT... (files, folders, glob patterns): estimate and replay
    each, write one row per log to DIR/summary.csv and DIR/summary.json.  A log that fails is
    reported and the rest go on; exit 1 when any failed or any --fail-if triggered.

    Each finished row is kept in DIR/summary.partial.jsonl until the summary is written, so
    that a batch interrupted (Ctrl-C, killed, a power loss) resumes where it stopped when run
    again with the same inputs and options."""
    from pathlib import Path

    from hydrolog.batch import PARTIAL_NAME, BatchConfig, Journal, RunOptions, run_batch, write_batch
    from hydrolog.cli.common import echo_json
    from hydrolog.errors import ConfigError, FailIfTriggered, HydrologError
    from hydrolog.metrics.summary import known_keys, parse_fail_if

    try:
        for e in fail_if:
            if parse_fail_if(e, known_keys()).delta:
                raise ConfigError(f"--fail-if '{e}': a signed threshold is a change between two runs; "
                                  f"use it with 'hydrolog compare'")
    except ConfigError as err:
        raise click.BadParameter(str(err), param_hint="--fail-if") from None
    check_output(out_dir, [rig_file, channel_map, *inputs], kind="folder",
                 writes=("summary.csv", "summary.json", PARTIAL_NAME))
    config = BatchConfig(jobs=jobs, fail_if=tuple(fail_if), dask_address=dask_address, dask_timeout=dask_timeout,
                         run=RunOptions(rig=rig_file, controller=controller, channel_map=channel_map))
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    journal = Journal(Path(out_dir) / PARTIAL_NAME, config.run, restart=restart)
    progress = _Progress(tty=sys.stdout.isatty() and not as_json, quiet=as_json)
    try:
        result = run_batch(inputs, config, on_item=progress.item, on_start=progress.start, journal=journal)
    finally:
        progress.close()
        journal.close(finished=False)
    csv, js = write_batch(result, out_dir)
    journal.close(finished=True)
    if as_json:
        echo_json(result.to_dict())
    else:
        for path, why in result.skipped:
            click.echo(f"skipped {path}: {why}")
        resumed = sum(it.resumed for it in result.items)
        if resumed:
            click.echo(f"resumed {resumed} rows from an interrupted run ({Path(out_dir) / PARTIAL_NAME})")
        for t in result.triggered:
            click.echo(f"FAIL-IF {t.detail}")
        click.echo(f"{len(result.rows)} of {len(result.items)} logs summarised -> {csv}, {js}")
    problems = []
    if result.failures:
        problems.append(f"{len(result.failures)} of {len(result.items)} logs failed: "
                        + ", ".join(it.path for it in result.failures))
    if result.triggered:
        problems.append("--fail-if triggered: " + "; ".join(t.detail for t in result.triggered))
    if problems:
        err = FailIfTriggered if not result.failures else HydrologError
        raise err("; ".join(problems))
