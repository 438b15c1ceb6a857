"""``hydrolog simulate SCENARIO -o OUT``: run the closed-loop simulator and write a log."""

from __future__ import annotations

import click

from hydrolog.cli.options import (check_output, check_payload, controller_option, duration_option, gains_controller_options,
                                  gains_options, json_option, load_options, output_option, rig_option, rig_seed_option,
                                  seed_option)


def render_simulation(path, log, tracking) -> str:
    """A few lines: what was written, tracking per joint (deg), the plant's diagnostics."""
    x = log.meta.extra
    d = x["plant"]
    lines = [f"{path}: {len(log)} samples over {log.duration:.3f} s, scenario {x['scenario']}, "
             f"controller {x['controller']}, rig {log.meta.rig} "
             + ("(ideal)" if x["ideal"] else f"(rig seed {x['rig_seed']}, noise seed {x['seed']})")]
    lines.append("  load schedule: " + ", ".join(f"{t:g} s: {m:g} kg" for t, m in x["load_schedule"]))
    s = tracking.stats
    lines.append("  tracking  " + "  ".join(f"j{i}: max {s[f'max_error_deg_j{i}']:.3f} rmse "
                                            f"{s[f'rmse_deg_j{i}']:.3f}" for i in range(1, log.n_joints + 1))
                 + " deg")
    lines.append("  saturation: " + ", ".join(f"{100 * f:.1f} %" for f in d["saturation_fraction"])
                 + "; longest " + ", ".join(f"{v:.3g} s" for v in d["longest_saturation_s"]))
    lines.append("  end stops: " + ", ".join(f"{v:.3g} s" for v in d["end_stop_time_s"])
                 + " in contact; closest " + ", ".join(f"{1000 * v:.1f} mm" for v in d["min_stop_margin_m"]))
    lines.append(f"  pump: peak demand {100 * d['pump_demand_ratio']:.1f} % of its flow, "
                 f"{d['over_demand_time_s']:.3g} s over it; supply min {d['min_supply_pressure_pa'] / 1e5:.1f} bar "
                 f"(sag {d['supply_sag_pa'] / 1e5:.1f} bar)")
    return "\n".join(lines)


@click.command()
@click.argument("scenario", metavar="SCENARIO")
@rig_option()
@controller_option()
@gains_options
@load_options()
@duration_option()
@rig_seed_option()
@seed_option()
@click.option("--ideal", is_flag=True, help="Nominal rig, no noise, quantization, Stribeck friction or deadband.")
@output_option("Log to write; its suffix picks the format (.csv, .mcap, ...; none: a ROS 2 bag folder).",
               required=True)
@json_option("Print the run's figures as one JSON object.")
def simulate(scenario, rig_file, controller, gains_file, force_gains, load_mass, load_schedule, duration, rig_seed,
             seed, ideal, output, as_json):
    """Run SCENARIO (a file or a name in recipes/scenarios: paper_p2p, handling, load_steps,
    load_switch, paper_sim) in closed loop on the simulated rig and write the log to OUT."""
    from hydrolog.cli.common import echo_json
    from hydrolog.cli.progress import working
    from hydrolog.io import write_log
    from hydrolog.metrics.tracking import log_tracking
    from hydrolog.rig import load_rig
    from hydrolog.sim import simulate as run

    rig = load_rig(rig_file)
    check_payload(rig, load_mass, load_schedule)
    options = gains_controller_options(gains_file, rig, controller, force_gains)
    check_output(output, [scenario, rig_file, gains_file])
    with working("simulate", quiet=as_json):
        log = run(scenario, rig=rig, controller=controller, load_mass=load_mass, load_schedule=load_schedule,
                  duration=duration, rig_seed=rig_seed, seed=seed, ideal=ideal, controller_options=options)
        path = write_log(log, output)
    tracking = log_tracking(log, rig)
    if as_json:
        s = tracking.stats
        n = log.n_joints
        echo_json({"output": str(path), "samples": len(log), "duration_s": log.duration,
                   **{k: log.meta.extra[k] for k in ("scenario", "controller", "seed", "rig_seed", "ideal",
                                                     "load_schedule")},
                   "tracking": {"max_error_deg": [s[f"max_error_deg_j{i}"] for i in range(1, n + 1)],
                                "rmse_deg": [s[f"rmse_deg_j{i}"] for i in range(1, n + 1)],
                                "iae_deg_s": [s[f"iae_deg_s_j{i}"] for i in range(1, n + 1)],
                                "cart_max_error_cm": s["cart_max_error_cm"]},
                   "plant": log.meta.extra["plant"]})
    else:
        click.echo(render_simulation(path, log, tracking))
