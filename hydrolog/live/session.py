"""Putting live mode together: open a python-can bus, build the codec, run the loop.

:func:`run_live` is what ``hydrolog live --can`` calls; :func:`run_emulated` runs live mode
against the rig emulator in one process on python-can's virtual bus, in lock-step, so a
scenario runs faster than real time.  In lock-step the emulator runs in the loop's own thread
(:class:`LockstepBus`: a period is stepped when the loop has answered it), so no period waits
for a thread hand-off; in real time (observe-only) it runs in a thread of its own.
"""

from __future__ import annotations

import contextlib
import threading
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator

from hydrolog.errors import HydrologError, LiveError
from hydrolog.io.channelmap import load_channel_map
from hydrolog.live.adapter import CanCodec
from hydrolog.live.config import LiveConfig, dbc_path
from hydrolog.live.emulator import RigEmulator
from hydrolog.live.loop import LiveLoop, LiveResult, StopRequested
from hydrolog.metrics.segments import estimate_summary


@contextlib.contextmanager
def stop_on_sigterm():
    """While inside, SIGTERM raises StopRequested (a KeyboardInterrupt) so the loop stops as on
    Ctrl-C; outside the main thread (where signals cannot be set) it does nothing."""
    import signal

    def handler(signum, frame):
        raise StopRequested("stopped by SIGTERM")

    try:
        old = signal.signal(signal.SIGTERM, handler)
    except ValueError:
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def check_record_room(duration: float, rig, codec: CanCodec, output: Path | None) -> None:
    """Refuse a run of ``duration`` s whose record would not fit on the disk it goes to: the spill
    beside ``output`` (or in the temporary folder without one) and the log beside it
    (:func:`hydrolog.sim.budget.check_disk`)."""
    import tempfile

    from hydrolog.live.loop import record_row_bytes
    from hydrolog.sim.budget import check_disk

    check_disk(duration, rig.sample_time, record_row_bytes(codec, rig.n),
               output.parent if output else Path(tempfile.gettempdir()), with_log=output is not None)


@contextlib.contextmanager
def spilled_record(output: Path | None) -> Iterator[Path]:
    """The spill file of a run's record (:func:`hydrolog.io.spill.spill_path_for`, beside
    ``output``), for a block that runs the loop and writes the log (docs/live.md, "The record").

    A block that ends cleanly has written the log (or wanted none): the spill is removed.  One
    that ends in an error keeps the spill when it holds a row and an output was asked for, and
    says where (``the record so far (N samples) is in SPILL: hydrolog convert SPILL -o LOG``): in
    a HydrologError's text, as a LiveError after Ctrl-C, as a note on any other exception
    (hydrolog's bug); else the spill is removed.
    """
    from hydrolog.io.spill import spill_info, spill_path_for

    spill = spill_path_for(output)
    try:
        yield spill
    except BaseException as err:
        try:
            rows = spill_info(spill).rows if output is not None else 0
        except HydrologError:  # empty: the run never started
            rows = 0
        if not rows:
            spill.unlink(missing_ok=True)
            raise
        where = f"the record so far ({rows} samples) is in {spill}: hydrolog convert {spill} -o {output}"
        if isinstance(err, HydrologError):
            raise type(err)(f"{err}; {where}") from err
        if isinstance(err, KeyboardInterrupt):
            raise LiveError(f"interrupted; {where}") from err
        err.add_note(where)
        raise
    spill.unlink(missing_ok=True)


def open_bus(interface: str, channel, **kwargs):
    """``can.Bus(interface=..., channel=...)``, its errors as LiveError naming the bus."""
    import can

    try:
        return can.Bus(interface=interface, channel=channel, **kwargs)
    except (can.CanError, OSError, ValueError, ImportError, NotImplementedError) as err:
        raise LiveError(f"CAN bus {interface}:{channel}: cannot open: {err}") from err


def make_codec(rig, config: LiveConfig, dbc=None, channel_map=None) -> CanCodec:
    """The CanCodec of ``dbc`` (a path or a recipes/dbc name; default the settings' DBC)."""
    cmap = None
    if channel_map is not None:
        cmap = load_channel_map(channel_map)
        if dbc is None and cmap.dbc:
            dbc = cmap.dbc_path()
    return CanCodec.from_dbc(dbc_path(dbc or config.dbc), n=rig.n, channel_map=cmap)


class LockstepBus:
    """The live side's python-can bus with the lock-step emulator behind it, in one thread.

    Every frame still goes through python-can: the loop sends on and receives from ``bus`` (its
    own connection to the virtual channel), the emulator talks on its own connection.  When the
    loop asks for a frame and none is queued, the emulator applies the command the loop has
    sent and puts the next period's frames on the channel (:meth:`RigEmulator.advance`); only
    when the emulator has nothing to give (a silent rig, the run's end) does the receive wait,
    for the loop's watchdog budget.  An exception raised by the emulator stops the loop as
    Ctrl-C does (valves to 0 V) and is kept in ``error`` for the caller to report.

    Parameters
    ----------
    bus : can.BusABC, the live side's bus
    emulator : RigEmulator, after :meth:`RigEmulator.begin`
    """

    def __init__(self, bus, emulator: RigEmulator):
        self.bus = bus
        self.emulator = emulator
        self.error: BaseException | None = None

    def send(self, msg, timeout=None) -> None:
        self.bus.send(msg, timeout)

    def recv(self, timeout=None):
        msg = self.bus.recv(timeout=0.0)
        if msg is not None:
            return msg
        try:
            moved = self.emulator.advance()
        except Exception as err:  # reported by run_emulated, as a thread's failure is
            self.error = err
            raise StopRequested(f"rig emulator failed: {err}") from err
        if moved:
            msg = self.bus.recv(timeout=0.0)
        return msg if msg is not None else self.bus.recv(timeout=timeout)

    def shutdown(self) -> None:
        self.bus.shutdown()


def run_live(bus, codec: CanCodec, rig, controller, config: LiveConfig, *, observe_only=False,
             lockstep=False, duration=None, max_samples=None, stop=None,
             on_status: Callable[[dict], None] | None = None, spill=None, spill_meta=None) -> LiveResult:
    """One live run on an open bus (see :class:`hydrolog.live.loop.LiveLoop`; ``spill``, a
    path: the record goes there as the run goes, :meth:`LiveLoop.run`)."""
    loop = LiveLoop(bus, codec, rig, controller, config, observe_only=observe_only, lockstep=lockstep)
    return loop.run(duration=duration, max_samples=max_samples, stop=stop, on_status=on_status,
                    spill=spill, spill_meta=spill_meta)


@dataclass(frozen=True)
class EmulatedRun:
    """A live run against the in-process emulator: ``live`` (LiveResult), ``emulator``
    (EmulatorResult), ``channel`` (the virtual bus channel used)."""

    live: LiveResult
    emulator: Any
    channel: str

    def m_true(self):
        """The emulator's payload per live sample, kg, shape (N,) (NaN where it has none)."""
        import numpy as np

        t = self.live.column("t")
        out = np.full(len(t), np.nan)
        if self.emulator is None or not len(self.emulator.t):
            return out
        period = self.live.stats["period"]
        k_emu = np.rint(self.emulator.t / period).astype(int)
        k_live = np.rint(t / period).astype(int)
        pos = np.searchsorted(k_emu, k_live)
        ok = (pos < len(k_emu)) & (k_emu[np.minimum(pos, len(k_emu) - 1)] == k_live)
        out[ok] = self.emulator.m_true[pos[ok]]
        return out

    def to_log(self, meta_extra=None):
        """The live record plus ``m_true`` (the emulator's truth, a label as docs/design.md allows)."""
        import dataclasses

        log = self.live.to_log(meta_extra)
        frame = log.frame.copy()
        frame["m_true"] = self.m_true()
        return dataclasses.replace(log, frame=frame)

    def write(self, path, meta_extra=None):
        """Write :meth:`to_log` as the log ``path`` (the spill's rows a block at a time where
        the format allows, :meth:`LiveResult.write`)."""
        return self.live.write(path, meta_extra, extra={"m_true": self.m_true()})

    def estimation(self) -> dict:
        """docs/design.md estimation figures per constant-load segment against the emulator's truth."""
        col = self.live.column
        return estimate_summary(col("t"), col("m_hat"), col("m_lo"), col("m_hi"), self.m_true(),
                                self.live.stats.get("events", ()))


def run_emulated(rig, scenario, controller, config: LiveConfig, codec: CanCodec, *, duration=None,
                 load_mass=None, load_schedule=None, rig_seed=None, seed=0, ideal=False,
                 observe_only=False, lockstep=True, faults=(), channel=None, live_bus=None,
                 on_status=None, plant_rig=None, spill=None, spill_meta=None) -> EmulatedRun:
    """Live mode against the rig emulator on python-can's virtual bus, in one process.

    Parameters
    ----------
    rig : Rig (the model the controller and the estimator use, e.g. a calibrated rig file)
    plant_rig : Rig the emulator perturbs by ``rig_seed`` into the physical rig (default ``rig``;
        with a calibrated ``rig`` pass the nominal rig file here, as the lab's machine stays
        the same machine)
    scenario : hydrolog.sim.Scenario; duration : s (default: the scenario's)
    controller : Controller or None (observe-only)
    lockstep : bool; the emulator waits for each command, stepped from the loop's receive in
        this thread (:class:`LockstepBus`); else it runs in real time in a thread of its own
        (observe-only forces real time)
    faults : iterable of hydrolog.live.emulator.Fault
    channel : virtual bus channel (default: a fresh unique one)
    live_bus : a bus to use on the live side instead of a new virtual one (fault tests)
    spill, spill_meta : the live record's spill file and its header's meta (:meth:`LiveLoop.run`)
    """
    duration = float(scenario.duration if duration is None else duration)
    lockstep = lockstep and not observe_only
    channel = channel or f"hydrolog-{uuid.uuid4().hex[:12]}"
    own_bus = live_bus is None
    bus = open_bus("virtual", channel) if own_bus else live_bus
    emu_bus = open_bus("virtual", channel)
    emu = RigEmulator.from_scenario(emu_bus, codec, plant_rig or rig, scenario, load_mass=load_mass,
                                    load_schedule=load_schedule, rig_seed=rig_seed, seed=seed,
                                    ideal=ideal, lockstep=lockstep,
                                    command_timeout=config.emulator.command_timeout, faults=faults)
    # build the loop (controller, estimator; compiled code loaded) before the emulator starts its clock
    loop_bus = bus
    if lockstep:
        loop_bus = LockstepBus(bus, emu)
    loop = LiveLoop(loop_bus, codec, rig, controller, config, observe_only=observe_only, lockstep=lockstep)
    n_samples = int(round(duration / rig.sample_time))
    box: dict[str, Any] = {}
    try:
        if lockstep:
            emu.begin(duration)
            live = loop.run(max_samples=n_samples, on_status=on_status, spill=spill, spill_meta=spill_meta)
            if loop_bus.error is None:
                box["result"] = emu.end()
            else:
                box["error"] = loop_bus.error
        else:
            live = _run_with_emulator_thread(loop, emu, duration, n_samples, config, box,
                                             dict(on_status=on_status, spill=spill, spill_meta=spill_meta))
    finally:
        emu_bus.shutdown()
        if own_bus:
            bus.shutdown()
    if "error" in box:
        raise LiveError(f"rig emulator failed: {box['error']}") from box["error"]
    return EmulatedRun(live=live, emulator=box.get("result"), channel=channel)


def _run_with_emulator_thread(loop: LiveLoop, emu: RigEmulator, duration, n_samples, config, box, run_kw):
    """The real-time emulator in a thread of its own while ``loop`` runs here (``run_kw``:
    :meth:`LiveLoop.run`'s keywords); its result (or its error) goes into ``box``."""
    stop = threading.Event()
    emu.warm_up()  # in this thread, before the emulator's clock and the loop's watchdog run

    def emulate():
        try:
            box["result"] = emu.run(duration, stop=stop)
        except BaseException as err:  # reported in the main thread
            box["error"] = err
            emu.ready.set()

    th = threading.Thread(target=emulate, name="hydrolog-rig-emulator", daemon=True)
    th.start()
    emu.ready.wait(10.0)
    try:
        return loop.run(max_samples=n_samples, **run_kw)
    finally:
        stop.set()
        th.join(timeout=config.emulator.command_timeout + 5.0)
