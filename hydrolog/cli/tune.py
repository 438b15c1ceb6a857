"""``hydrolog tune RIG [-o diarc.toml]``: DIARC (and C1) gains derived from a rig file."""

from __future__ import annotations

import click


@click.command()
@click.argument("rig_file", metavar="RIG")
@click.option("-o", "--output", type=click.Path(dir_okay=False),
              help="Write the controller config here (a diarc.toml for --controller's config) instead of stdout.")
@click.option("--json", "as_json", is_flag=True, help="Print the derived gains as one JSON object.")
def tune(rig_file, output, as_json):
    """Derive DIARC's k1, k2, k3, gamma1, gamma2, d1_max and d2_max (and C1's PID gains, as
    comments) for RIG (a rig file or a name in recipes/rigs) from its sample time, valves, and
    each joint's inertia and hydraulic natural frequency over its workspace and payload range
    (docs/tuning.md).  Each number carries a comment saying how it was derived."""
    from pathlib import Path

    from hydrolog.cli.common import echo_json, rig_option_value, write_text_atomic
    from hydrolog.control.diarc import DEFAULT_CONFIG
    from hydrolog.control.tuning import derive_diarc, derive_pid, tuned_config_toml
    from hydrolog.errors import ConfigError
    from hydrolog.recipes import read_toml

    rig = rig_option_value(rig_file)
    common, _ = read_toml(DEFAULT_CONFIG, "controllers", "controller config")
    text = tuned_config_toml(rig, dict(common.get("common", {})))
    if output:
        out = Path(output).resolve()
        inputs = [Path(p).resolve() for p in (rig.source, DEFAULT_CONFIG) if p]
        if any(out == p for p in inputs):
            raise ConfigError(f"{output}: is an input of this command (the rig file or the default "
                              "controller config); name another output")
        write_text_atomic(output, text)
    if as_json:
        g, p = derive_diarc(rig), derive_pid(rig)
        echo_json({"rig": rig.name, "output": output,
                   "diarc": {k: list(getattr(g, k)) for k in ("k1", "k2", "k3", "gamma1", "gamma2", "d1_max", "d2_max")},
                   "pid": {k: list(getattr(p, k)) for k in ("kp", "ki", "kd", "kff", "i_max")},
                   "why": {**g.why, **{f"pid.{k}": v for k, v in p.why.items()}}})
    elif output:
        click.echo(f"{output}: DIARC gains for rig {rig.name} (docs/tuning.md)")
    else:
        click.echo(text, nl=False)
