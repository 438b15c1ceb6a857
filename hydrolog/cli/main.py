"""The ``hydrolog`` entry point: a lazy click group, so ``hydrolog --help`` answers at once.

Each command lives in its own module and is imported only when it runs (evo's lazy entry
points).  The global ``--recipes DIR`` puts DIR in front of ``HYDROLOG_RECIPES`` while the
command runs (:func:`hydrolog.recipes.prepended`): every recipe name the command, the library
and its worker processes look up is found there first.  Every error becomes one ``Error: ...``
line and exit code 1, usage errors exit 2 (docs/cli.md); ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import importlib
import sys

import click

#: command name -> (module, attribute, one-line help shown by ``hydrolog --help``)
COMMANDS: dict[str, tuple[str, str, str]] = {
    "simulate": ("hydrolog.cli.simulate", "simulate", "Run the closed-loop simulator and write a log."),
    "inspect": ("hydrolog.cli.inspect", "inspect", "List what a log holds: channels, rates, ranges, gaps."),
    "convert": ("hydrolog.cli.convert", "convert", "Convert a log between formats (CSV, MCAP, bags, MAT, CAN)."),
    "rig": ("hydrolog.cli.rig", "rig", "Rig description tools (URDF export)."),
    "report": ("hydrolog.cli.report", "report", "Report on logs or traces: md, self-contained html, json, PNGs."),
    "batch": ("hydrolog.cli.batch", "batch", "Summarise many logs in parallel (processes or Dask), for CI."),
    "compare": ("hydrolog.cli.compare", "compare", "Two runs or summaries side by side, with the change of every figure."),
    "live": ("hydrolog.cli.live", "live", "Run the controller and the payload estimator live on the rig's CAN bus."),
    "sim-rig": ("hydrolog.cli.sim_rig", "sim_rig", "Emulate the rig on a CAN bus (the simulated plant speaking the DBC)."),
    "estimate": ("hydrolog.cli.estimate", "estimate", "Payload mass with its 95 % interval and load-change events."),
    "calibrate": ("hydrolog.cli.calibrate", "calibrate", "Identify link masses, friction, offsets and the valves from an empty-arm log."),
    "study": ("hydrolog.cli.study", "study", "Run a paper experiment (recipes/studies/*.toml)."),
    "replay": ("hydrolog.cli.replay", "replay", "Open-loop replay: what a controller and the estimator would have done."),
    "tune": ("hydrolog.cli.tune", "tune", "Derive DIARC (and PID) gains from a rig file, with how each was found."),
    "recipes": ("hydrolog.cli.recipes", "recipes", "List the known recipes and where each comes from; copy one out to edit."),
}


class LazyGroup(click.Group):
    def list_commands(self, ctx):
        return sorted(COMMANDS)

    def get_command(self, ctx, name):
        if name not in COMMANDS:
            return None
        mod, attr, _ = COMMANDS[name]
        return getattr(importlib.import_module(mod), attr)

    def format_commands(self, ctx, formatter):
        rows = [(name, COMMANDS[name][2]) for name in self.list_commands(ctx)]
        with formatter.section("Commands"):
            formatter.write_dl(rows)

    def invoke(self, ctx):
        """Run the command; every error that is not click's own ends in one ``Error:`` line.

        A :class:`~hydrolog.errors.HydrologError` is the user's problem (a bad file, a missing
        channel) and prints as it is; any other exception is hydrolog's bug and prints as
        ``Error: internal error ...`` with where it happened; Ctrl-C prints ``Error: interrupted``.
        All exit with code 1 (docs/cli.md); ``--debug`` lets the exception through, traceback
        and all.  Usage errors (exit 2) and ``--help`` stay click's.
        """
        from hydrolog.errors import HydrologError
        from hydrolog.recipes import prepended

        debug = bool(ctx.params.get("debug"))
        try:
            with prepended(ctx.params.get("recipes") or ()):
                return super().invoke(ctx)
        except (click.exceptions.ClickException, click.exceptions.Exit, click.exceptions.Abort):
            raise
        except HydrologError as err:
            if debug:
                raise
            message = _one_line(err)
        except KeyboardInterrupt:
            if debug:
                raise
            message = "interrupted"
        except BrokenPipeError:  # stdout closed early (`hydrolog inspect LOG | head`): nothing to say
            _silence_stdout()
            ctx.exit(1)
        except Exception as err:  # noqa: BLE001 - the last line of defence: no traceback without --debug
            if debug:
                raise
            message = f"internal error: {_where(err)} (rerun with --debug for the traceback)"
        click.echo(f"Error: {message}", err=True)
        ctx.exit(1)


def _where(err: BaseException) -> str:
    """``TypeName: message (at module.py:line)`` of an unexpected exception, on one line."""
    import traceback
    from pathlib import Path

    frames = traceback.extract_tb(err.__traceback__)
    at = f" (at {Path(frames[-1].filename).name}:{frames[-1].lineno})" if frames else ""
    return f"{type(err).__name__}: {_one_line(err)}{at}"


def _silence_stdout() -> None:
    """Point stdout at /dev/null so that the interpreter's final flush does not fail again."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


def _one_line(err: Exception) -> str:
    return " ".join(str(err).split()) or type(err).__name__


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--debug", is_flag=True, help="Show tracebacks instead of one-line errors.")
@click.option("--recipes", "recipes", multiple=True, metavar="DIR",
              type=click.Path(exists=True, file_okay=False),
              help="A folder of your own recipes (rigs/, scenarios/, maps/, ...), searched by name before "
                   "HYDROLOG_RECIPES and the packaged ones; repeatable.")
@click.version_option(package_name="hydrolog")
@click.pass_context
def cli(ctx, debug, recipes):
    """hydrolog: payload mass and tracking from hydraulic-manipulator logs."""
    ctx.ensure_object(dict)
    ctx.obj["debug"] = debug


def main(argv=None):
    """Console-script entry point."""
    return cli.main(args=argv, prog_name="hydrolog")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
