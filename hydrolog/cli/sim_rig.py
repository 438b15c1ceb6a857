"""``hydrolog sim-rig --can``: the simulated plant speaking the rig's DBC on a CAN bus."""

from __future__ import annotations

import click

from hydrolog.cli.common import echo_json, rig_option_value
from hydrolog.cli.options import (bus_options, check_payload, duration_option, json_option, load_options, map_option,
                                  rig_option, rig_seed_option, seed_option)


@click.command("sim-rig")
@click.option("--can", "use_can", is_flag=True, help="Speak CAN (the one transport there is).")
@bus_options
@map_option("Channel map naming the DBC signals.")
@rig_option()
@click.option("--scenario", default="load_steps", show_default=True, help="Scenario: reference and payload.")
@load_options()
@duration_option("Seconds to emulate (default: the scenario's).")
@rig_seed_option()
@seed_option("Sensor noise seed.")
@click.option("--ideal", is_flag=True, help="The nominal rig without noise, friction effects or deadband.")
@click.option("--lockstep", is_flag=True, help="Advance one period per valve command received (faster than real time).")
@click.option("--fault", "faults", multiple=True, metavar="KIND@T",
              help="Inject a fault at T s: silence, bad_length, angle_range, error_frame.")
@json_option("Print the run's figures as JSON.")
def sim_rig(use_can, interface, channel, bitrate, dbc, channel_map, rig_file, settings, scenario, load_mass,
            load_schedule, duration, rig_seed, seed, ideal, lockstep, faults, as_json):
    """Emulate the rig on a CAN bus: send the sensor frames every period, apply the valve
    commands received (zero-order hold), in real time or in lock-step with a live loop.

    python-can's virtual bus lives inside one process (use `hydrolog live --can --emulate`);
    between two processes on one machine use `--interface udp_multicast --channel 239.74.163.99`
    on both sides."""
    from hydrolog.live.config import load_live_config
    from hydrolog.live.emulator import Fault, RigEmulator
    from hydrolog.live.session import make_codec, open_bus
    from hydrolog.sim import load_scenario

    if not use_can:
        raise click.UsageError("sim-rig needs --can (the rig's CAN bus is the one transport)")
    from hydrolog.sim.budget import check_fits

    rig = rig_option_value(rig_file)
    check_payload(rig, load_mass, load_schedule)
    sc = load_scenario(scenario)
    check_fits(sc.duration if duration is None else duration, rig.sample_time)
    config = load_live_config(settings)
    codec = make_codec(rig, config, dbc=dbc, channel_map=channel_map)
    fault_list = [Fault.parse(f) for f in faults]
    kw = {"bitrate": bitrate} if bitrate else {}
    bus = open_bus(interface, channel, **kw)
    try:
        emu = RigEmulator.from_scenario(bus, codec, rig, sc, load_mass=load_mass, load_schedule=load_schedule,
                                        rig_seed=rig_seed, seed=seed, ideal=ideal, lockstep=lockstep,
                                        command_timeout=config.emulator.command_timeout, faults=fault_list)
        try:
            result = emu.run(float(sc.duration if duration is None else duration))
        except KeyboardInterrupt:
            click.echo("interrupted", err=True)
            return
    finally:
        bus.shutdown()
    st = dict(result.stats)
    if as_json:
        echo_json(st)
    else:
        click.echo(f"stopped: {st['stop_reason']}")
        click.echo(f"periods: {st['periods']} ({st['periods'] * rig.sample_time:.2f} s in {st['wall_s']:.2f} s wall, "
                   f"{st['realtime_factor'] or 0:.1f}x real time, {'lock-step' if lockstep else 'real time'})")
        click.echo(f"frames: {st['frames_sent']} sent, {st['commands_received']} valve commands received, "
                   f"{st['late_periods']} late periods")
    if st.get("partner_silent"):
        from hydrolog.errors import LiveError

        raise LiveError(f"the live side fell silent: {st['stop_reason']} after {st['periods']} periods "
                        f"(lock-step stops without its partner)")
