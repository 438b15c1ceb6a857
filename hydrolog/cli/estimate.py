"""``hydrolog estimate``: payload mass with its 95 % interval, events and figures from a log."""

from __future__ import annotations

import click

from hydrolog.cli.options import check_output, json_option, map_option, output_option, rig_option


def _fmt(v, spec=".3f"):
    return "-" if v is None else format(v, spec)


def render_summary(stats: dict, source: str) -> str:
    """The short human summary of an estimate."""
    lo, hi = stats["ci95_kg"]
    lines = [f"{source}: payload {stats['mass_kg']:.3f} kg (95 % {lo:.3f} .. {hi:.3f} kg), "
             f"estimating {stats['estimate']} with rig {stats.get('rig_source') or stats['rig']}"]
    conv = stats["converged_at_s"]
    lines.append(f"  converged at {_fmt(conv, '.2f')} s" if conv is not None else "  never converged")
    for i, s in enumerate(stats["segments"], 1):
        row = (f"  segment {i}: {s['t_start_s']:.2f}-{s['t_end_s']:.2f} s  {s['mass_kg']:.3f} kg"
               f" [{s['ci95_kg'][0]:.3f}, {s['ci95_kg'][1]:.3f}]")
        if "true_mass_kg" in s:
            err = "n/a" if s["error_pct"] is None else f"{s['error_pct']:+.2f} %"
            row += f"  true {s['true_mass_kg']:.3f} kg, error {err}"
        row += (f"  converged after {s['convergence_s']:.2f} s" if s["settled"] else "  never settled")
        lines.append(row)
    ev = stats["events"]
    if ev:
        lines.append("  load changes detected at " + ", ".join(f"{e['t']:.2f} s" for e in ev))
    det = stats.get("excitation_detail") or {}
    lines.append(f"  excitation {stats['excitation']:.3f}: {det.get('message', '')}".rstrip(": "))
    skipped = stats["skipped_samples"] + stats["dropped_samples"]
    if skipped:
        lines.append(f"  skipped {stats['skipped_samples']} samples with NaN and "
                     f"{stats['dropped_samples']} missing from the time axis ({stats['gaps']} gaps); "
                     f"the estimate was held through them")
    if not stats.get("rig_calibrated", True):
        lines.append(f"  rig file not calibrated: the interval includes +-{stats.get('ci95_tolerance_kg', 0.0):.3f} kg "
                     f"for its tolerances (calibrate on an empty-arm log of this machine to tighten it)")
    lines.append(f"  verdict: {stats.get('verdict', 'ok')}")
    cmd = stats.get("command")
    if cmd:
        lines.append(f"  whole command (read, estimate, write) {cmd['wall_s']:.2f} s: "
                     f"{cmd['log_seconds_per_s']:.0f} x real time; estimator alone "
                     f"{stats['log_seconds_per_s']:.0f} x real time ({stats['samples_per_s']:.0f} samples/s)")
    else:
        lines.append(f"  estimator alone: {stats['samples_per_s']:.0f} samples/s, "
                     f"{stats['log_seconds_per_s']:.0f} x real time")
    return "\n".join(lines)


@click.command()
@click.argument("log_file", metavar="LOG", type=click.Path(dir_okay=True))
@rig_option()
@map_option()
@click.option("--config", "config_file", default=None, metavar="TOML",
              help="Estimator settings (recipes/estimators/*.toml or a name there).")
@click.option("--estimate", "what", default=None,
              type=click.Choice(["payload", "payload+friction", "payload+friction+offsets", "all"]),
              help="Which parameters of eq. 6 to estimate (overrides the settings).")
@output_option("Write the trace (m_hat, interval, theta_hat, excitation, events): .csv or .mcap.",
               metavar="TRACE")
@json_option()
@click.option("--strict", is_flag=True,
              help="Exit 1 when the verdict is doubtful too (for CI); unusable always exits 1.")
def estimate(log_file, rig_file, channel_map, config_file, what, output, as_json, strict):
    """Estimate the payload mass online over LOG, as the rig's controller would see it.

    Every estimate carries a verdict (docs/verdicts.md): ok; doubtful (each warning printed
    as a 'Warning:' line on stderr, exit 0, or 1 with --strict); unusable (an 'Error:' line,
    exit 1)."""
    import dataclasses
    import time

    started = time.perf_counter()   # the command's own clock: imports, read, estimate, write

    from hydrolog.cli.common import dumps, rig_option_value
    from hydrolog.errors import VerdictError
    from hydrolog.estimation import estimate_log, load_estimator_config
    from hydrolog.io import read_log, write_log

    check_output(output, [log_file, rig_file, channel_map, config_file])
    log = read_log(log_file, channel_map)
    rig = rig_option_value(rig_file)
    cfg = load_estimator_config(config_file)
    if what:
        cfg = dataclasses.replace(cfg, estimate=what)
    res = estimate_log(log, rig, cfg)
    stats = res.stats
    if stats["verdict"] == "unusable":
        if as_json:
            click.echo(dumps(stats))
        raise VerdictError(f"{log_file}: no payload figure from this log: {stats['warnings'][0]}")
    if output:
        write_log(res.to_trace(), output)
    wall = max(time.perf_counter() - started, 1e-9)
    res.stats["command"] = {"wall_s": wall, "log_seconds_per_s": log.duration / wall}
    if as_json:
        click.echo(dumps(stats))
    else:
        click.echo(render_summary(stats, str(log_file)))
    for w in stats["warnings"]:
        click.echo(f"Warning: {w}", err=True)
    if strict and stats["verdict"] != "ok":
        raise VerdictError(f"{log_file}: verdict {stats['verdict']} ({len(stats['warnings'])} warning(s)) "
                           f"and --strict was given")
