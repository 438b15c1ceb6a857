"""``hydrolog tune RIG [-o diarc.toml]``: DIARC (and C1) gains derived from a rig file."""

from __future__ import annotations

import click

from hydrolog.cli.options import json_option, output_option


@click.command()
@click.argument("rig_file", metavar="RIG")
@output_option("Write the controller config (a diarc.toml) here instead of stdout.", kind="file",
               metavar="FILE")
@json_option("Print the derived gains and how each was found as one JSON object.")
@click.option("--verify", is_flag=True,
              help="Run C2 with the derived set on RIG's own simulated machines, drawn within its "
                   "tolerances (paper_p2p, half and full payload_max, 3 draws, 60 s each): keep the better of "
                   "the rule's one open choice (d2_hat's raised integral zero on a slew), and report the set's "
                   "worst error per joint, with a warning above 0.2 deg.  6-12 runs: seconds to a minute.")
def tune(rig_file, output, as_json, verify):
    """Derive DIARC's k1, k2, k3, gamma1, gamma2, d1_max, d2_max and deadband_comp (and C1's PID gains, as
    comments) for RIG (a rig file or a name in recipes/rigs) from its sample time, valves, and
    each joint's inertia and hydraulic natural frequency over its workspace and payload range
    (docs/tuning.md).  Each number carries a comment saying how it was derived."""
    import dataclasses

    from hydrolog.cli.common import echo_json, rig_option_value
    from hydrolog.cli.options import check_output
    from hydrolog.control.diarc import DEFAULT_CONFIG
    from hydrolog.control.tuning import derive_deadband_comp, derive_diarc, derive_pid, tuned_config_toml
    from hydrolog.recipes import read_toml

    rig = rig_option_value(rig_file)
    check_output(output, [p for p in (rig.source, DEFAULT_CONFIG) if p], kind="file")
    common, _ = read_toml(DEFAULT_CONFIG, "controllers", "controller config")
    check = None
    if verify:
        from hydrolog.cli.progress import working
        from hydrolog.sim.verify import verify_free_zero

        with working(f"tune --verify {rig.name}", quiet=as_json):
            check = verify_free_zero(rig)
        for line in check.notes():
            click.echo(line, err=True)
    raise_zero = True if check is None else check.raise_free_zero
    text = tuned_config_toml(rig, dict(common.get("common", {})), raise_free_zero=raise_zero,
                             notes=check.notes() if check is not None else ())
    db, why = derive_deadband_comp(rig)
    if db is None:
        click.echo(f"Warning: {rig.source or rig.name}: {why} "
                   f"({common.get('common', {}).get('deadband_comp', 0.0)} V, lab4dof's hand-tuned figure); "
                   "state the valves' overlap to have it derived", err=True)
    if output:
        from hydrolog.io.atomic import write_text_atomic

        write_text_atomic(output, text)
    if as_json:
        g, p = derive_diarc(rig, raise_free_zero=raise_zero), derive_pid(rig)
        echo_json({"rig": rig.name, "output": output,
                   "diarc": {**{k: list(v) for k, v in dataclasses.asdict(g.gains).items()},
                             "d1_max": list(g.d1_max), "d2_max": list(g.d2_max),
                             "velocity_bandwidth": g.velocity_bandwidth, "valve_lead": g.valve_lead,
                             "deadband_comp": g.deadband_comp},
                   "pid": {k: list(getattr(p.gains, k)) for k in ("kp", "ki", "kd", "kff", "i_max")},
                   "why": {**g.why, **{f"pid.{k}": v for k, v in p.why.items()}},
                   "verify": None if check is None else check.to_dict()})
    elif output:
        click.echo(f"{output}: DIARC gains for rig {rig.name} (docs/tuning.md)")
    else:
        click.echo(text, nl=False)
