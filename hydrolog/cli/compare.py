"""``hydrolog compare A B``: two runs side by side, the change of every figure, CI thresholds."""

from __future__ import annotations

import click

from hydrolog.cli.options import controller_option, fail_if_option, json_option, map_option, rig_option


def _fail_if_exprs(values):
    from hydrolog.errors import ConfigError
    from hydrolog.metrics.summary import known_keys, parse_fail_if

    try:
        return [parse_fail_if(v, known_keys()) for v in values]
    except ConfigError as err:
        raise click.BadParameter(str(err), param_hint="--fail-if") from None


def _render(comparisons, triggers) -> str:
    from hydrolog.report.render import format_cell

    lines = []
    for comp in comparisons:
        fr = comp.to_frame()
        fr = fr[fr[["a", "b"]].notna().any(axis=1)]
        lines.append(f"A: {comp.name_a}")
        lines.append(f"B: {comp.name_b}")
        w = max([len("figure")] + [len(k) for k in fr["figure"]])
        lines.append(f"{'figure':<{w}}  {'A':>11}  {'B':>11}  {'B - A':>11}  {'change':>9}")
        for r in fr.itertuples(index=False):
            d = "–" if r.delta is None or r.delta != r.delta else f"{r.delta:+.4g}"
            p = "–" if r.delta_pct is None or r.delta_pct != r.delta_pct else f"{r.delta_pct:+.1f} %"
            lines.append(f"{r.figure:<{w}}  {format_cell(r.a):>11}  {format_cell(r.b):>11}  {d:>11}  {p:>9}")
        lines.append("")
    for t in triggers:
        lines.append(("FAIL  " if t.triggered else "ok    ") + t.detail)
    return "\n".join(lines).rstrip()


@click.command()
@click.argument("a")
@click.argument("b")
@rig_option()
@controller_option(from_log=True)
@map_option()
@fail_if_option("Exit 1 when EXPR holds: 'error_pct>+1' on the change B - A, 'rmse_deg>+10%' on the "
                "relative change, 'max_error_deg>0.7' on B itself. Repeatable.")
@json_option("Print one JSON object.")
def compare(a, b, rig_file, controller, channel_map, fail_if, as_json):
    """Compare runs A and B (logs, traces, or summary.json from report or batch): every
    figure of both, and its change B - A, as evo_res does."""
    from hydrolog.cli.common import echo_json
    from hydrolog.errors import FailIfTriggered
    from hydrolog.metrics.summary import check_comparison
    from hydrolog.pipeline import compare_inputs

    from pathlib import Path

    from hydrolog.errors import LogReadError

    exprs = _fail_if_exprs(fail_if)
    for p in (a, b):
        if not Path(p).exists():
            raise LogReadError(f"{p}: no such file or folder")
    comps = compare_inputs(a, b, rig=rig_file, controller=controller, channel_map=channel_map)
    triggers = [t for c in comps for t in check_comparison(exprs, c)]
    if as_json:
        echo_json({"comparisons": [c.to_dict() for c in comps], "fail_if": [t.to_dict() for t in triggers]})
    else:
        click.echo(_render(comps, triggers))
    hit = [t for t in triggers if t.triggered]
    if hit:
        raise FailIfTriggered("--fail-if triggered: " + "; ".join(t.detail for t in hit))
