"""The one progress helper: a bar on a terminal, plain lines otherwise, nothing with --json."""

import io

from hydrolog.cli.progress import Progress, working


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_working_is_silent_off_a_terminal_and_on_a_terminal_clears_its_line():
    quiet = io.StringIO()
    with working("simulate", stream=quiet, after=0.0):
        import time

        time.sleep(1.3)
    assert quiet.getvalue() == ""
    tty = _Tty()
    with working("simulate", stream=tty, after=0.0):
        time.sleep(1.3)
    out = tty.getvalue()
    assert "simulate: 1 s" in out and out.endswith("\r")
    silent = _Tty()
    with working("simulate", stream=silent, after=0.0, quiet=True):
        time.sleep(1.2)
    assert silent.getvalue() == ""


def test_progress_plain_lines_and_quiet(capsys):
    p = Progress("study", tty=False, quiet=False)
    p.start(2)
    p.step("a", "[1/2] a")
    p.step("b", "[2/2] b")
    p.close()
    assert capsys.readouterr().out == "[1/2] a\n[2/2] b\n"
    q = Progress("study", tty=False, quiet=True)
    q.start(1)
    q.step("a", "[1/1] a")
    q.close()
    assert capsys.readouterr().out == ""
