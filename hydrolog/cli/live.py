"""``hydrolog live --can``: the controller and the payload estimator on the rig's CAN bus."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import click

from hydrolog.cli.common import echo_json, rig_option_value
from hydrolog.cli.options import (Finite, bus_options, check_output, check_payload, controller_option, duration_option,
                                  gains_controller_options, gains_options, json_option, load_options, map_option,
                                  output_option, rig_option, rig_seed_option, seed_option)


def _output_path(output: str) -> Path:
    """-o LOG: the suffix picks the format; no suffix means MCAP."""
    p = Path(output)
    return p if p.suffix else p.with_name(p.name + ".mcap")


@click.command("live")
@click.option("--can", "use_can", is_flag=True, help="Talk to the rig over CAN (the one transport there is).")
@bus_options
@map_option("Channel map naming the DBC signals (default: signal names).")
@controller_option()
@gains_options
@rig_option()
@click.option("--observe-only", is_flag=True, help="Estimate only: send no frame at all.")
@click.option("--lockstep", is_flag=True,
              help="The rig side advances one period per command (the emulator's lock-step mode).")
@duration_option("Stop after this many seconds of samples (default: until stopped, or the scenario's).")
@click.option("--rate-limit", type=Finite(0.0, lo_open=True, unit="V/s"), default=None,
              help="Valve command slew limit, V/s (overrides settings).")
@click.option("--emulate", "scenario", default=None,
              help="Run the rig emulator with SCENARIO in this process on the virtual bus, in lock-step.")
@load_options("With --emulate: ")
@rig_seed_option("With --emulate: physical rig seed (default the lab's).")
@seed_option("With --emulate: sensor noise seed.")
@click.option("--plant-rig", default=None,
              help="With --emulate: the nominal rig file the emulator perturbs into the lab's machine "
                   "(default: --rig; give it when --rig is a calibrated file).")
@output_option("Record everything received and sent (MCAP unless the suffix says).", metavar="LOG")
@json_option("Print the run's figures as JSON.")
def live(use_can, interface, channel, bitrate, dbc, channel_map, controller, gains_file, force_gains, rig_file,
         settings, observe_only,
         lockstep, duration, rate_limit, scenario, load_mass, load_schedule, rig_seed, seed, plant_rig, output,
         as_json):
    """Run the controller and the payload estimator live on the rig's CAN bus.

    Frames are decoded with the DBC, one sample is assembled per period, the controller's
    valve commands are sent back (saturated and rate-limited).  A watchdog, range checks and
    bus errors set every valve to 0 V and stop with exit 1.  Ctrl-C stops cleanly (valves to
    0 V, the record written complete)."""
    from hydrolog.control import make_controller
    from hydrolog.errors import LiveError
    from hydrolog.live.config import load_live_config, validate_config
    from hydrolog.live.loop import format_status
    from hydrolog.live.session import (check_record_room, make_codec, open_bus, run_emulated, run_live,
                                       spilled_record, stop_on_sigterm)

    if not use_can:
        raise click.UsageError("live mode needs --can (the rig's CAN bus is the one transport)")
    rig = rig_option_value(rig_file)
    plant = rig_option_value(plant_rig) if plant_rig else rig
    options = gains_controller_options(gains_file, rig, controller, force_gains)
    if scenario is not None:
        from hydrolog.sim import load_scenario
        from hydrolog.sim.budget import check_fits

        check_payload(plant, load_mass, load_schedule)
        sc = load_scenario(scenario)
        check_fits(sc.duration if duration is None else duration, rig.sample_time)  # the emulator's record
    elif load_mass is not None or load_schedule is not None:
        raise click.UsageError("--load-mass and --load-schedule need --emulate")
    out = _output_path(output) if output else None
    if out:
        check_output(out, [rig_file, plant_rig, settings, dbc, channel_map, scenario, gains_file])
    config = load_live_config(settings)
    if rate_limit is not None:
        config = dataclasses.replace(config, safety=dataclasses.replace(config.safety, rate_limit=rate_limit))
    config = validate_config(config, "--rate-limit")
    codec = make_codec(rig, config, dbc=dbc, channel_map=channel_map)
    run_s = sc.duration if scenario is not None and duration is None else duration
    if run_s is not None:
        check_record_room(run_s, rig, codec, out)
    ctrl = None if observe_only else make_controller(controller, rig, **options)

    status = None
    if sys.stderr.isatty() and not as_json:
        def status(st):
            click.echo("\r" + format_status(st), nl=False, err=True)

    # the record goes to a spill file as the run goes (beside the output, or in the temporary
    # folder without one) and becomes the output at the end (docs/live.md, "The record")
    meta = {"bus": "virtual" if scenario is not None else f"{interface}:{channel}", "dbc": codec.source,
            "controller": getattr(ctrl, "name", None), "emulated": {"scenario": scenario} if scenario else None}
    with spilled_record(out) as spill:
        with stop_on_sigterm():  # kill / systemd stop ends like Ctrl-C: valves to 0 V, record written
            if scenario is not None:
                run = run_emulated(rig, sc, ctrl, config, codec, duration=duration,
                                   load_mass=load_mass, load_schedule=load_schedule, rig_seed=rig_seed, seed=seed,
                                   observe_only=observe_only, on_status=status, plant_rig=plant,
                                   spill=spill, spill_meta=meta)
                result = run.live
                extra = {"emulated": {"scenario": scenario, **dict(run.emulator.stats)} if run.emulator else None}
                bus_name = f"virtual:{run.channel}"
                write = run.write
                estimation = run.estimation() if result.stats["samples"] else None
            else:
                kw = {"bitrate": bitrate} if bitrate else {}
                bus = open_bus(interface, channel, **kw)
                try:
                    result = run_live(bus, codec, rig, ctrl, config, observe_only=observe_only, lockstep=lockstep,
                                      duration=duration, on_status=status, spill=spill, spill_meta=meta)
                finally:
                    bus.shutdown()
                extra = {}
                bus_name = f"{interface}:{channel}"
                write = result.write
                estimation = None
        if status is not None:
            click.echo("", err=True)
        st = result.stats
        written = None
        if out and st["samples"]:
            written = write(out, {**extra, "bus": bus_name, "dbc": codec.source, "controller": st["controller"]})
    if st["fault"]:
        where = f"; record in {written}" if written else ""
        valves = {True: "; valves set to 0 V", None: "; no command was ever sent"}.get(st["valves_zeroed"], "")
        raise LiveError(f"{st['stop_reason']}{valves}{where}")
    if as_json:
        out = {**st, "output": str(written) if written else None}
        if estimation is not None:
            out["estimation"] = estimation
        echo_json(out)
        return
    lo, hi = st["ci95_kg"]
    click.echo(f"stopped: {st['stop_reason']}")
    click.echo(f"samples: {st['samples']} ({st['log_s']:.2f} s of log in {st['wall_s']:.2f} s wall, "
               f"{st['realtime_factor'] or 0:.1f}x real time)")
    click.echo(f"payload: {st['mass_kg']:.3f} kg, 95 % interval [{lo:.3f}, {hi:.3f}] kg")
    click.echo(f"loop: decode + step + encode {st['loop_ms_mean']:.2f} ms mean, "
               f"{st['loop_ms_p99']:.2f} ms p99, {st['loop_ms_max']:.2f} ms max, period {rig.sample_time * 1e3:.0f} ms")
    click.echo(f"frames: {st['frames_received']} received, {st['frames_sent']} sent, "
               f"{st['incomplete_periods']} incomplete periods")
    for seg in (estimation or {}).get("segments", []):
        conv = "never settled" if seg["convergence_s"] is None else f"settled after {seg['convergence_s']:.2f} s"
        err = "" if seg.get("error_pct") is None else f" ({seg['error_pct']:+.1f} %)"
        click.echo(f"segment {seg['t_start_s']:7.2f}-{seg['t_end_s']:7.2f} s: true {seg['true_mass_kg']:.2f} kg, "
                   f"estimate {seg['mass_kg']:.3f} kg{err}, {conv}")
    if written:
        click.echo(f"record: {written}")
