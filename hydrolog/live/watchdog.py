"""The live loop's watchdog: sensor silence and period overrun.

Times are seconds on one monotonic clock (``time.perf_counter`` in the loop; tests pass
their own numbers).  :func:`silence_expired` and :func:`overrun` are the plain rules;
:class:`Watchdog` holds the time of the last complete sample and answers how long the loop
may still wait for the next frame, so that a receive never outlasts the deadline by more
than a fraction of a period.
"""

from __future__ import annotations


def silence_expired(last_ok: float, now: float, timeout: float) -> bool:
    """True once ``timeout`` s have passed since the last complete sample at ``last_ok``."""
    return now - last_ok > timeout


def overrun(elapsed: float, period: float, factor: float = 1.0) -> bool:
    """True when one sample's decode + step + encode (``elapsed`` s) took over ``factor`` periods."""
    return elapsed > factor * period


class Watchdog:
    """Sensor-silence and overrun watchdog.

    Parameters
    ----------
    period : float, s, the rig's sample time
    periods : int, silent periods tolerated (real time)
    overrun_factor : float, compute budget per sample in periods
    timeout : float or None, s; overrides ``periods * period`` (lock-step mode, where the
        emulator computes between frames and wall time is the only clock)
    startup : float or None, s to wait for the first complete sample (at least ``timeout``)
    """

    def __init__(self, period: float, periods: int = 4, overrun_factor: float = 1.0,
                 timeout: float | None = None, startup: float | None = None):
        self.period = period
        self.periods = periods
        self.overrun_factor = overrun_factor
        self.timeout = timeout if timeout is not None else periods * period
        self.startup = self.timeout if startup is None else max(startup, self.timeout)
        self.last_ok: float | None = None
        self.fed = False

    def start(self, now: float) -> None:
        """Arm the watchdog (the loop starts listening at ``now``): until the first complete
        sample it waits ``startup`` s (nothing has been sent yet, so nothing is at stake)."""
        self.last_ok = now
        self.fed = False

    def feed(self, now: float) -> None:
        """A complete sample arrived at ``now``."""
        self.last_ok = now
        self.fed = True

    @property
    def current_timeout(self) -> float:
        return self.timeout if self.fed else self.startup

    def expired(self, now: float) -> bool:
        return self.last_ok is not None and silence_expired(self.last_ok, now, self.current_timeout)

    def wait_budget(self, now: float) -> float:
        """How long the next receive may block: up to the deadline, at most half a period."""
        if self.last_ok is None:
            return 0.5 * self.period
        left = self.last_ok + self.current_timeout - now
        return max(0.0, min(left, 0.5 * self.period)) + 1e-4

    def overran(self, elapsed: float) -> bool:
        return overrun(elapsed, self.period, self.overrun_factor)

    def reason(self) -> str:
        if not self.fed:
            return f"watchdog: no complete sensor sample within {self.startup:.3g} s of the start"
        if self.timeout == self.periods * self.period:
            return (f"watchdog: no complete sensor sample for {self.periods} periods "
                    f"({self.timeout * 1e3:.0f} ms)")
        return f"watchdog: no complete sensor sample for {self.timeout:.3g} s (lock-step)"
