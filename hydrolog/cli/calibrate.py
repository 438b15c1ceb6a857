"""``hydrolog calibrate``: link masses, friction, offsets and the valves from an empty-arm log -> rig file."""

from __future__ import annotations

import click

from hydrolog.cli.options import check_output, json_option, map_option, output_option, rig_option


@click.command()
@click.argument("log_file", metavar="LOG", type=click.Path(dir_okay=True))
@rig_option("Rig file or name to start from.")
@map_option()
@click.option("--config", "config_file", default=None, metavar="TOML", help="Estimator settings (filters, weights).")
@output_option("Rig file to write; `hydrolog estimate --rig RIG_OUT.toml` takes it.", required=True,
               kind="file", metavar="RIG_OUT.toml")
@click.option("--offsets/--no-offsets", default=False, show_default=True,
              help="Also identify constant torque offsets (nearly collinear with gravity over P2P motion).")
@json_option("Print the identified values as JSON.")
@click.option("--force", is_flag=True,
              help="Write the rig file even when the starting rig file cannot explain the log (the warning "
                   "goes into its header).")
def calibrate(log_file, rig_file, channel_map, config_file, output, offsets, as_json, force):
    """Identify link masses, friction, torque offsets and the valves from an empty-arm LOG (no
    payload) by batch least squares on the estimator's filtered regressors, and write a rig
    file.  Where the log has the valve commands (u1..u4), each valve's flow gain (its rated
    flow) and the spools' overlap come from the chambers' flows (docs/verdicts.md).

    The rig file written marks each identified value: determined by the log, poorly
    determined, at its bound or kept from the starting file.  When the fitted model still
    leaves a joint's torque residual beyond what the rig file's noise and tolerances allow,
    the log is not of the machine the starting rig file describes: nothing is written and
    the command exits 1 (--force writes it, with the warning in its header)."""
    import datetime

    from hydrolog.cli.common import dumps, rig_option_value
    from hydrolog.errors import VerdictError
    from hydrolog.io.atomic import write_text_atomic
    from hydrolog.estimation import load_estimator_config
    from hydrolog.estimation.calibrate import calibrate as identify, calibration_notes
    from hydrolog.estimation.verdict import misfit_text
    from hydrolog.io import read_log
    from hydrolog.rig import rig_to_toml

    check_output(output, [log_file, rig_file, channel_map, config_file], kind="file")
    log = read_log(log_file, channel_map)
    rig = rig_option_value(rig_file)
    rig_out, rep = identify(log, rig, load_estimator_config(config_file), offsets=offsets)
    rms = ", ".join(f"{v:.2f}" for v in rep["residual_rms_Nm"])
    fit = rep["model_fit"]
    misfit = "" if fit["fits"] else (
        f"the starting rig file {rig.source or rig.name} cannot explain {log_file}: after the fit, "
        f"{misfit_text(fit, rig)}")
    if misfit and not force:
        raise VerdictError(f"{misfit}; nothing written: use the rig file of the machine that recorded the log "
                           f"(or --force to write it anyway)")
    valves = ("" if rep["valves"]["status"] is None else
              "; each valve's rated flow (its flow gain, eq. 5) and the spools' overlap, from the log's "
              "commands, angles and pressures")
    header = (f"Calibrated by `hydrolog calibrate` on {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC\n"
              f"from the empty-arm log {log_file} ({rep['samples']} samples), starting from rig "
              f"{rig.source or rig.name}.\n"
              f"Identified (batch LS on the filtered regressors, m_t = 0): link masses, Coulomb and "
              f"viscous friction{', torque offsets' if offsets else ''}{valves}.\n"
              "Everything else is copied from the starting rig. "
              f"Residual RMS per joint: {rms} N m.\n"
              f"Each identified value says after it whether the log determined it (docs/verdicts.md).")
    if misfit:
        header += f"\nWARNING (written with --force): {misfit}. Do not trust the values below."
    write_text_atomic(output, rig_to_toml(rig_out, header, calibration_notes(rep)))
    if misfit:
        click.echo(f"Warning: {misfit}; written anyway (--force)", err=True)
    if as_json:
        click.echo(dumps({**rep, "output": str(output)}))
    else:
        click.echo(f"{output}: calibrated from {log_file} ({rep['samples']} samples)")
        for k, v in rep["identified"].items():
            se, sd = rep["standard_error"].get(k), rep["prior_sd"].get(k)
            held = f" (+- {se:.3g}; the rig file's tolerance +- {sd:.3g})" if se and sd else ""
            flag = {"at_bound": "   at its bound: this log does not tell it",
                    "poorly_determined": "   poorly determined by this log" + held,
                    "kept": "   kept from the starting rig file"}.get(rep["status"][k], "")
            click.echo(f"  {k:6s} {v:10.3f}   (was {rep['nominal'][k]:.3f}){flag}")
        click.echo(f"  residual RMS per joint: {rms} N m")
        for line in valve_lines(rep["valves"], rig):
            click.echo(line)


#: how each valve status reads in the summary
_VALVE_STATUS = {"poorly_determined": "poorly determined by this log",
                 "implausible": "NOT identified: the fit is outside 0.5..2 x the file's (a command in other "
                                "units or of the other sign?); kept",
                 "misfit": "NOT identified: the valve law leaves over 10 % of its chambers' flows unexplained "
                           "(chambers or ports swapped in the channel map?); kept",
                 "not_excited": "NOT identified: the valve barely opened; kept",
                 "kept": "kept: the rig file states its valves exact (tolerances.valve_flow = 0)"}


def valve_lines(valves: dict, rig) -> list[str]:
    """The summary's lines for the valves' flow gains (hydrolog.estimation.valves)."""
    if valves["status"] is None:
        return [f"  valves: {valves['reason']}"]
    out = []
    for i, (st, r) in enumerate(zip(valves["status"], valves["ratio"])):
        j = rig.joints[i].valve
        se = valves["standard_error"][i]
        rated = j.rated_flow * r * 6e4  # L/min
        flag = _VALVE_STATUS.get(st, "")
        out.append(f"  valve_{i + 1} {rated:8.2f} L/min rated (was {j.rated_flow * 6e4:.2f}; x {r:.4f}"
                   + (f" +- {se:.4f}" if se is not None else "") + ")" + (f"   {flag}" if flag else ""))
    ov = valves["overlap"]
    was = "none stated" if ov["nominal"] is None else f"was {ov['nominal']:.3f}"
    se = f" +- {ov['standard_error']:.2g}" if ov["standard_error"] else ""
    text = {"determined": "", "poorly_determined": "   poorly determined by this log",
            "at_bound": "   NOT identified: the scan's best lies on its edge; the file's kept",
            "not_excited": "   NOT identified: no valve opened; the file's kept",
            "kept": "   the file's"}[ov["status"]]
    out.append(f"  overlap {ov['value']:8.3f} V{se} ({was}){text}")
    return out
