"""``hydrolog recipes``: what recipes are known, by kind and origin; copy one out to edit."""

from __future__ import annotations

import click

from hydrolog.cli.options import json_option


def render_recipes(rows, path) -> str:
    """The listing: the search path, then each kind's recipes with where each comes from."""
    lines = ["search path (first wins):"]
    lines += [f"  {d}  [{origin}]{'' if d.is_dir() else '  (missing)'}" for d, origin in path]
    kind = None
    for r in rows:
        if r.kind != kind:
            kind = r.kind
            lines.append(f"{kind}:")
        note = "  (shadowed by an earlier folder)" if r.shadowed else ""
        lines.append(f"  {r.name:28s} {r.origin:10s} {r.path}{note}")
    return "\n".join(lines)


@click.group(invoke_without_command=True)
@json_option("Print the listing as JSON.")
@click.pass_context
def recipes(ctx, as_json):
    """List the known recipes (rigs, scenarios, studies, controllers, estimators, live settings,
    maps, DBC files) by kind, with where each comes from: the folders of --recipes and
    HYDROLOG_RECIPES first, then the ones packaged with hydrolog."""
    if ctx.invoked_subcommand is not None:
        return
    from hydrolog import recipes as rc
    from hydrolog.cli.common import echo_json

    rows, path = rc.known(), rc.search_path()
    if as_json:
        echo_json({"search_path": [{"folder": str(d), "origin": o, "exists": d.is_dir()} for d, o in path],
                   "recipes": [{"kind": r.kind, "name": r.name, "origin": r.origin, "path": str(r.path),
                                "shadowed": r.shadowed} for r in rows]})
    else:
        click.echo(render_recipes(rows, path))


@recipes.command("copy")
@click.argument("name")
@click.argument("dest", metavar="DIR", type=click.Path(file_okay=False))
@click.option("--force", is_flag=True, help="Overwrite the file if it exists.")
def copy(name, dest, force):
    """Copy recipe NAME (``lab4dof``-style, or ``kind/name`` when names clash: ``rigs/lab4dof``)
    to DIR/<kind>/<file>, to edit; then pass the file's path, or --recipes DIR to use it by name."""
    import shutil

    from hydrolog import recipes as rc
    from hydrolog.io.atomic import atomic_file

    src, out = rc.copy_target(name, dest, force=force)
    with atomic_file(out) as tmp:
        shutil.copyfile(src, tmp)
    click.echo(str(out))
