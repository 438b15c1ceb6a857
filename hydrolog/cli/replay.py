"""``hydrolog replay LOG``: what a controller and the estimator would have done on a recorded log."""

from __future__ import annotations

import click

from hydrolog.cli.options import (check_output, controller_option, gains_controller_options, gains_options, json_option,
                                  map_option, output_option, rig_option)


def render_replay(source, result, output=None) -> str:
    """Human summary: tracking per joint (deg), ucmd vs u (V), the estimate."""
    s = result.stats
    lines = [f"{source}: replayed {s['samples']} samples through '{s['controller']}' "
             f"({s['samples_per_s']:.0f} samples/s, {s['log_s_per_s']:.1f} log s per s)"]
    tab = result.to_frame()
    for _, r in tab.iterrows():
        parts = []
        if "max_error_deg" in tab:
            parts.append(f"max |e| {r.max_error_deg:.3f} deg, RMSE {r.rmse_deg:.3f} deg, IAE {r.iae_deg_s:.3f} deg s")
        if "ucmd_max_diff_v" in tab:
            parts.append(f"ucmd - u: max {r.ucmd_max_diff_v:.3g} V, RMS {r.ucmd_rms_diff_v:.3g} V")
        lines.append(f"  j{int(r.joint)}: " + ";  ".join(parts))
    if result.tracking is None:
        lines.append("  no qref channels: no tracking figures")
    else:
        c = result.tracking.cartesian()
        lines.append(f"  load point: max {c['max_error_cm']:.3f} cm, RMSE {c['rmse_cm']:.3f} cm, "
                     f"95 % of the time within {c['p95_cm']:.3f} cm")
    if s["command"] is None:
        lines.append("  no u channels: commanded voltage not compared")
    est = s["estimate"]
    if est is None:
        lines.append("  no pressure channels: no estimate")
    else:
        lo, hi = est["ci95_kg"]
        conv = est["converged_at_s"]
        lines.append(f"  payload estimate {est['mass_kg']:.3f} kg (95 %: {lo:.3f} .. {hi:.3f} kg), "
                     + ("never converged" if conv is None else f"converged at {conv:.2f} s")
                     + f", {len(est['events'])} load-change event(s)")
    if output:
        lines.append(f"  trace written to {output}")
    return "\n".join(lines)


@click.command()
@click.argument("log_path", metavar="LOG", type=click.Path(dir_okay=True))
@controller_option(from_log=True)
@gains_options
@rig_option()
@map_option()
@output_option("Write the trace (input columns + ucmd1..4 + the estimator's); suffix picks the format.",
               metavar="TRACE")
@json_option()
def replay(log_path, controller, gains_file, force_gains, rig_file, channel_map, output, as_json):
    """Open-loop replay of LOG: recompute, sample by sample, what the controller would have
    commanded (ucmd) and what the payload estimator would have estimated; report the tracking
    of the recorded motion, commanded against recorded valve voltage, and the estimate."""
    from hydrolog.cli.common import echo_json
    from hydrolog.control.base import controller_for
    from hydrolog.io import read_log, write_log
    from hydrolog.replay import replay_log
    from hydrolog.rig import load_rig

    check_output(output, [log_path, rig_file, channel_map, gains_file])
    rig = load_rig(rig_file)
    log = read_log(log_path, channel_map=channel_map)
    name = controller_for(log.meta.extra, controller)
    options = gains_controller_options(gains_file, rig, name, force_gains)
    result = replay_log(log, rig, controller=name, controller_options=options)
    written = str(write_log(result.trace, output)) if output else None
    if as_json:
        echo_json({"log": str(log_path), "output": written, **result.stats})
    else:
        click.echo(render_replay(log_path, result, written))
