"""``hydrolog inspect LOG``: what a log holds (topics, channels, rates, ranges, gaps, issues)."""

from __future__ import annotations

import click

from hydrolog.cli.options import json_option, map_option, rig_option


def _fmt(v, spec="{:.4g}"):
    return "-" if v is None else spec.format(v)


def render_inspect(res) -> str:
    """Plain-text report of an :class:`hydrolog.io.inspect.InspectResult`."""
    s = res.stats
    lines = [f"{res.path}: {res.format}" + (f", map {s.get('map')}" if s.get("map") else "")]
    if res.usable:
        lines.append(f"  {s['rows']} rows over {s['duration_s']:.3f} s"
                     + (f", sample period {s['sample_period_s']:.4g} s" if s.get("sample_period_s") else "")
                     + (f", rig {s['rig']}" if s.get("rig") else ""))
    if res.topics:
        lines.append("  contents:")
        w = max(len(t.name) for t in res.topics)
        wt = max(len(t.type) for t in res.topics)
        for t in res.topics:
            rate = f"{t.rate:.4g} Hz" if t.rate else ""
            lines.append(f"    {t.name:<{w}}  {t.type:<{wt}}  {t.count:>8}  {rate}")
    if res.channels:
        lines.append("  channels (SI):")
        lines.append(f"    {'name':<8} {'unit':<4} {'count':>7} {'rate Hz':>8} {'min':>12} {'max':>12} "
                     f"{'NaN runs':>8} {'longest s':>9}")
        for c in res.channels:
            lines.append(f"    {c.name:<8} {c.unit:<4} {c.count:>7} {_fmt(c.rate_hz):>8} "
                         f"{_fmt(c.min):>12} {_fmt(c.max):>12} {c.nan_runs:>8} {c.longest_nan_s:>9.3g}")
    if res.issues:
        lines.append("  issues:")
        lines += [f"    - {i}" for i in res.issues]
    if res.error:
        lines.append(f"  not usable: {res.error}")
    for use, miss in res.needs.items():
        lines.append(f"  {use} needs: " + "; ".join(miss))
    if res.plausibility is not None:
        found = res.plausibility.findings
        lines.append(f"  against rig {res.rig}: " + ("plausible" if not found else f"{len(found)} finding(s)"))
        lines += [f"    - {f.level}: {f.message}" for f in found]
    if res.usable and not res.needs:
        lines.append({"ok": "  usable for estimation and tracking",
                      "doubtful": "  usable for estimation and tracking, with the doubts above",
                      "unusable": "  not usable for estimation: see the findings above"}[res.verdict])
    return "\n".join(lines)


@click.command()
@click.argument("log", type=click.Path(exists=False))
@map_option()
@rig_option("Rig file or name to check the log against, as estimate does.")
@json_option("Print one JSON object.")
def inspect(log, channel_map, rig_file, as_json):
    """List what LOG holds: format, duration, topics with types and counts, canonical channels
    with rate, count, range and gaps, what the reader found wrong, what a map would need, and
    what a check against the rig file finds (the same checks as estimate's, docs/verdicts.md).
    Works on logs hydrolog cannot use too: it still lists their contents."""
    from hydrolog.cli.common import echo_json, rig_option_value
    from hydrolog.io.inspect import inspect_log

    res = inspect_log(log, channel_map, rig_option_value(rig_file))
    if as_json:
        echo_json(res.to_dict())
    else:
        click.echo(render_inspect(res))
