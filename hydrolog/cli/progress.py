"""Progress on long work, one helper for every command (batch, study, simulate, convert).

- :class:`Progress`: counted items (a batch's logs, a study's runs): a click progress bar on a
  terminal, one plain line per item otherwise (CI logs), nothing with ``--json``;
- :func:`working`: one piece of work of unknown length (a simulation, a conversion): after a few
  seconds on a terminal, an elapsed-time line on stderr that is cleared at the end; nothing when
  not on a terminal or with ``--json``.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time

import click


class Progress:
    """Items done out of a known total.

    label : shown before the bar; tty : draw a bar (else plain lines); quiet : print nothing
    """

    def __init__(self, label: str, tty: bool, quiet: bool):
        self.label, self.tty, self.quiet = label, tty, quiet
        self.bar = None
        self.held: list[str] = []

    def start(self, total: int) -> None:
        if self.tty and not self.quiet:
            self.bar = click.progressbar(length=total, label=self.label, file=sys.stdout, show_pos=True,
                                         show_eta=True, item_show_func=lambda p: p)
            self.bar.__enter__()

    def step(self, name: str, line: str, keep: bool = False) -> None:
        """One item done: ``name`` beside the bar, or ``line`` printed; ``keep`` prints ``line``
        after the bar too (failures)."""
        if self.quiet:
            return
        if self.bar is not None:
            if keep:
                self.held.append(line)
            self.bar.update(1, name)
        else:
            click.echo(line)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)
            self.bar = None
        for ln in self.held:
            click.echo(ln)
        self.held = []


@contextlib.contextmanager
def working(label: str, quiet: bool = False, after: float = 3.0, stream=None):
    """Show ``label: N s`` on a terminal's stderr while the block runs longer than ``after`` s."""
    stream = stream or sys.stderr
    if quiet or not getattr(stream, "isatty", lambda: False)():
        yield
        return
    done = threading.Event()
    t0 = time.monotonic()
    shown = []

    def run():
        while not done.wait(1.0):
            el = time.monotonic() - t0
            if el >= after:
                stream.write(f"\r{label}: {el:.0f} s ")
                stream.flush()
                shown.append(True)

    th = threading.Thread(target=run, daemon=True)
    th.start()
    try:
        yield
    finally:
        done.set()
        th.join()
        if shown:
            stream.write("\r" + " " * (len(label) + 12) + "\r")
            stream.flush()
