"""The live step loop: CAN frames in, one Sample per period, controller and estimator, command out.

The loop calls the very objects that open-loop replay calls (``make_controller`` and
:class:`hydrolog.estimation.PayloadEstimator`): a DIARC controller carries its own estimator
(``controller.estimator``), which the loop then only reads; with PID the loop feeds a
separate estimator after the controller's step, as replay does.

Per sample (:func:`live_step`, the textbook form): range checks, ``controller.step``,
saturation and rate limit, estimator update.  :class:`LiveLoop` adds the bus around it:
receive, decode (:class:`hydrolog.live.adapter.CanCodec`), assemble
(:class:`hydrolog.live.adapter.SampleAssembler`), encode, send, watchdog, record.

Safety (docs/design.md, "Live mode"): nothing is sent before the first complete sample; a
watchdog trip, a period overrun, an out-of-range sample, a malformed frame, an error frame or a
bus exception sends one command frame of 0 V on every valve at once (within the same period)
and stops the loop with ``stats["fault"]`` true and ``stats["stop_reason"]`` saying why.  A normal end
(duration, stop event, Ctrl-C) also leaves the valves at 0 V.  ``--observe-only`` sends no
frame at all, ever.

What is recorded is what the controller saw (decoded, scaled values: a recorded log replays
to the same commands), ``u1..un`` = the controller's command (V), ``usent1..n`` = what went
on the bus after saturation, rate limit and the DBC's quantization, and the estimate.
"""

from __future__ import annotations

import dataclasses
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np
import pandas as pd

from hydrolog.errors import LiveError, LogWriteError
from hydrolog.estimation import PayloadEstimator
from hydrolog.io.log import Log, LogMeta
from hydrolog.live.adapter import CanCodec, SampleAssembler, frame_message
from hydrolog.live.safety import Safety
from hydrolog.live.watchdog import Watchdog
from hydrolog.step import Estimator, Sample
from hydrolog.trace import TraceRecorder


class StopRequested(KeyboardInterrupt):
    """Raised (from a signal handler) to stop the loop as Ctrl-C does; the text is the reason."""


# ====================================================================== one sample, plain


def live_step(sample: Sample, controller, estimator, safety: Safety, *, observe_only=False,
              estimator_in_controller=False):
    """One period of live mode without the bus.

    Parameters
    ----------
    sample : Sample (decoded, SI)
    controller : Controller or None (observe-only)
    estimator : hydrolog.step.Estimator, or None
    safety : Safety (its rate limiter keeps the last command)
    observe_only : bool, no command at all
    estimator_in_controller : bool, the controller updates the estimator itself in step()

    Returns
    -------
    (reason, u_cmd, u_send) : str or None; ndarray (n,) V or None; ndarray (n,) V or None.
        ``reason`` set means stop: nothing was stepped.
    """
    reason = safety.check(sample)
    if reason is not None:
        return reason, None, None
    u_cmd = u_send = None
    if not observe_only:
        u_cmd = np.asarray(controller.step(sample), float).copy()
        u_send = safety.limit(u_cmd)
    if estimator is not None and not (estimator_in_controller and not observe_only):
        estimator.update(sample)
    return None, u_cmd, u_send


def estimator_for(controller, rig, observe_only: bool) -> tuple[Estimator, bool]:
    """(estimator, inside_controller): the controller's own estimator if it has one (DIARC),
    else a new PayloadEstimator."""
    own = getattr(controller, "estimator", None) if controller is not None else None
    if isinstance(own, Estimator):
        return own, True
    return PayloadEstimator(rig), False


# ====================================================================== result


@dataclass(frozen=True)
class LiveResult:
    """What a live run recorded.

    columns : tuple of column names: t, q1..n, pa, pb, ps, qref (what the controller saw),
        u1..n (controller command, V), usent1..n (sent on the bus, V), m_hat, m_lo, m_hi (kg),
        loop_ms (decode + step + encode of that sample, ms)
    stats : mapping: samples, frames_received, frames_sent, incomplete_periods, stop_reason,
        fault (bool), valves_zeroed (True: the 0 V frame went out at the end; False: it could
        not be sent; None: nothing was ever sent), wall_s, log_s, realtime_factor, loop_ms_mean, loop_ms_p99, loop_ms_max,
        mass_kg, ci95_kg, events, observe_only
    rows : ndarray (N, len(columns)) of every sample (SI units; NaN where absent), when the
        run was recorded in memory; else None
    spill : Path of the spill file the rows are in (:mod:`hydrolog.io.spill`), when the run
        spilled; else None
    """

    columns: tuple[str, ...]
    stats: Mapping[str, Any] = field(default_factory=dict)
    rows: np.ndarray | None = None
    spill: Path | None = None

    @property
    def table(self) -> np.ndarray:
        """Every row, shape (N, len(columns)) (read from the spill, whole, when it spilled)."""
        if self.spill is None:
            return self.rows
        from hydrolog.io.spill import read_spill

        return read_spill(self.spill)[1]

    def column(self, name: str) -> np.ndarray:
        """One column, shape (N,) (read a block at a time from the spill when it spilled)."""
        j = self.columns.index(name)
        if self.spill is None:
            return self.rows[:, j]
        from hydrolog.io.spill import iter_spill, spill_info

        parts = [b[:, j].copy() for b in iter_spill(spill_info(self.spill))]
        return np.concatenate(parts) if parts else np.zeros(0)

    def to_frame(self) -> pd.DataFrame:
        from hydrolog.io.spill import record_frame

        return record_frame(self.table, self.columns)

    def log_meta(self, meta_extra: Mapping[str, Any] | None = None) -> LogMeta:
        """The record's LogMeta (meta.extra["kind"] = "live", the events, the stats)."""
        extra = {"kind": "live", "events": list(self.stats.get("events", [])),
                 "live": {k: v for k, v in self.stats.items() if k != "events"}}
        extra.update(meta_extra or {})
        return LogMeta(start_time=self.stats.get("start_time"), source="live", format="live",
                       rig=self.stats.get("rig"), sample_period=self.stats.get("period"), extra=extra)

    def to_log(self, meta_extra: Mapping[str, Any] | None = None):
        """The record as a hydrolog Log (meta.extra["kind"] = "live")."""
        return Log(self.to_frame(), self.log_meta(meta_extra))

    def write(self, path, meta_extra: Mapping[str, Any] | None = None,
              extra: Mapping[str, np.ndarray] | None = None) -> Path:
        """Write the record as the log ``path`` (format from the suffix), with ``extra``
        columns beside its own: from the spill (CSV a block at a time,
        :func:`hydrolog.live.record.write_spill_log`) or from memory, the same bytes."""
        meta = self.log_meta(meta_extra)
        if self.spill is not None:
            from hydrolog.io.spill import spill_info
            from hydrolog.live.record import write_spill_log

            return write_spill_log(spill_info(self.spill), path, meta, extra)
        from hydrolog.io import write_log

        frame = self.to_frame()
        for c, v in (extra or {}).items():
            frame[c] = v
        return write_log(Log(frame, meta), path)


# ====================================================================== the loop


def record_blocks(codec: CanCodec) -> tuple[str, ...]:
    """The blocks (hydrolog.trace) a live run records with ``codec``: what the controller saw,
    commanded and sent, the estimate, the loop's time."""
    return (("t", "q", "pa", "pb") + (("ps",) if codec.has_ps else ()) + (("qref",) if codec.has_qref else ())
            + ("u", "usent", "m_hat", "m_lo", "m_hi", "loop_ms"))


def record_row_bytes(codec: CanCodec, n: int) -> int:
    """Bytes one sample takes in the spill (:mod:`hydrolog.io.spill`: 8 a column)."""
    from hydrolog.trace import block_columns

    return 8 * sum(len(block_columns(b, n)) for b in record_blocks(codec))


class LiveLoop:
    """Live mode on one CAN bus.

    Parameters
    ----------
    bus : can.BusABC (any python-can interface)
    codec : CanCodec (the DBC)
    rig : hydrolog.rig.Rig (sample time, limits)
    controller : Controller or None (observe-only)
    config : hydrolog.live.config.LiveConfig
    observe_only : bool, estimate only, send nothing
    lockstep : bool, the other side advances one period per command (the emulator's lock-step
        mode): the watchdog counts wall seconds (``safety.lockstep_timeout``), not periods,
        the sample clock counts periods, and there is no overrun check (the rig waits for
        the command, so a late one is no hazard; on a shared machine it is only load)
    clock : callable -> s, monotonic (time.perf_counter)
    """

    def __init__(self, bus, codec: CanCodec, rig, controller, config, *, observe_only=False,
                 lockstep=False, clock: Callable[[], float] = time.perf_counter):
        if controller is None and not observe_only:
            raise LiveError("live mode needs a controller unless it only observes")
        self.bus = bus
        self.codec = codec
        self.rig = rig
        self.controller = None if observe_only else controller
        self.config = config
        self.observe_only = observe_only
        self.lockstep = lockstep
        self.clock = clock
        self.period = rig.sample_time
        s = config.safety
        self.safety = Safety(rig, s)
        self.watchdog = Watchdog(self.period, s.watchdog_periods, s.overrun_factor,
                                 timeout=s.lockstep_timeout if lockstep else None, startup=s.startup_timeout)
        self.assembler = SampleAssembler(codec, self.period, clock="count" if lockstep else "timestamp",
                                         require_reference=not observe_only)
        self.estimator, self._est_inside = estimator_for(self.controller, rig, observe_only)
        # compiled code loaded (or compiled) now, before any clock runs (an emulator is started
        # after this): DiarcController.warm_up, PayloadEstimator.warm_up (hydrolog.step.warm_up)
        for obj in (self.controller, None if self._est_inside else self.estimator):
            if callable(getattr(obj, "warm_up", None)):
                obj.warm_up()
        #: the recorded columns (hydrolog.trace): what the controller saw, commanded and sent
        self._blocks = record_blocks(codec)
        self.n = rig.n

    # ------------------------------------------------------------------ bus helpers
    def _send(self, u) -> np.ndarray:
        """Encode and send ``u``; returns what the valve receives (decoded back)."""
        cmd = self.codec.command
        data = self.codec.encode_command(u)
        self.bus.send(frame_message(cmd.frame_id, data, extended=cmd.is_extended_frame))
        self.frames_sent += 1
        return self.codec.decode_command(data)

    def _zero_valves(self) -> str | None:
        """Send 0 V on every valve (if anything was ever sent); returns an error text or None.

        Sets ``self.zeroed``: True once the 0 V frame went out, False when it could not, None
        when nothing was ever sent (observe-only, or no complete sample yet).
        """
        if self.observe_only or self.frames_sent == 0:
            self.zeroed = None
            return None
        try:
            self._send(np.zeros(self.n))
            self.safety.reset()
        except Exception as err:  # the bus may be the thing that failed
            self.zeroed = False
            return f"could not send the 0 V command: {err}"
        self.zeroed = True
        return None

    # ------------------------------------------------------------------ run
    def run(self, *, duration: float | None = None, max_samples: int | None = None, stop=None,
            on_status: Callable[[dict], None] | None = None, spill=None,
            spill_meta: Mapping[str, Any] | None = None) -> LiveResult:
        """Run until ``duration`` s of samples, ``max_samples``, ``stop.is_set()``, Ctrl-C or a fault.

        ``spill`` : a path: the record goes to this spill file as the run goes
        (:mod:`hydrolog.io.spill`; ``spill_meta`` in its header), memory holds one chunk of
        rows; None: the record is kept in memory.  A spill that cannot be written stops the
        run as a fault does (valves to 0 V).

        Returns a LiveResult whatever the ending (a fault is in its stats, not raised), so the
        caller can write the record before it reports the fault.
        """
        import can

        if self.controller is not None:
            self.controller.reset()
        if not self._est_inside:
            self.estimator.reset()
        self.safety.reset()
        self.assembler.reset()
        rec = TraceRecorder(self._blocks, self.n)
        start_time = time.time()
        sink = None
        if spill is not None:
            from hydrolog.io.spill import FLUSH_S, Spill

            sink = Spill(spill, rec.columns, {"rig": self.rig.name, "period": self.period,
                                              "start_time": start_time, "meta": dict(spill_meta or {})})
            rec.spill_to(sink, every=round(FLUSH_S / self.period))
        self.frames_sent = 0
        self.zeroed = None
        frames_in = 0
        fault = False
        reason = ""
        wall0 = self.clock()
        self.watchdog.start(wall0)
        last_status = wall0
        compute = deque(maxlen=200)  # the status line's recent loop times

        def stop_for(why: str, is_fault: bool = True):
            nonlocal fault, reason
            fault = is_fault
            err = self._zero_valves()
            reason = why if err is None else f"{why}; {err}"

        try:
            while True:
                if stop is not None and stop.is_set():
                    stop_for("stopped", is_fault=False)
                    break
                try:
                    msg = self.bus.recv(timeout=self.watchdog.wait_budget(self.clock()))
                except (can.CanError, OSError, ValueError) as err:
                    stop_for(f"bus error: {err}")
                    break
                now = self.clock()
                if msg is None:
                    if self.watchdog.expired(now):
                        stop_for(self.watchdog.reason())
                        break
                    continue
                if msg.is_error_frame:
                    stop_for(f"bus error: error frame received (data {bytes(msg.data).hex() or 'none'})")
                    break
                if msg.is_remote_frame or not self.codec.knows(msg.arbitration_id):
                    continue
                frames_in += 1
                try:
                    if self.codec.is_command(msg.arbitration_id):
                        # someone else's command (observe-only on a running rig): record it
                        u_seen = self.codec.decode_command(bytes(msg.data))
                        row = rec.last_row()
                        if self.observe_only and row is not None:
                            rec.put(row, "u", u_seen)
                        continue
                    values = self.codec.decode(msg.arbitration_id, bytes(msg.data))
                except LiveError as err:
                    stop_for(f"malformed frame: {err}")
                    break
                sample = self.assembler.push(msg.arbitration_id, values, msg.timestamp)
                if sample is None:
                    if self.watchdog.expired(now):
                        stop_for(self.watchdog.reason())
                        break
                    continue
                # ---------------------------------------------------- one complete sample
                t0 = self.clock()
                why, u_cmd, u_want = live_step(sample, self.controller, self.estimator, self.safety,
                                               observe_only=self.observe_only,
                                               estimator_in_controller=self._est_inside)
                if why is not None:
                    self._record(rec, sample, None, None, np.nan)
                    stop_for(why)
                    break
                u_sent = None
                if u_want is not None:
                    try:
                        u_sent = self._send(u_want)
                    except LiveError as err:
                        self._record(rec, sample, u_cmd, None, np.nan)
                        stop_for(str(err))
                        break
                    except (can.CanError, OSError) as err:
                        self._record(rec, sample, u_cmd, None, np.nan)
                        stop_for(f"bus error on send: {err}")
                        break
                elapsed = self.clock() - t0
                compute.append(elapsed)
                self._record(rec, sample, u_cmd, u_sent, elapsed)
                self.watchdog.feed(self.clock())
                if not self.lockstep and self.watchdog.overran(elapsed):
                    stop_for(f"period overrun: decode + step + encode took {elapsed * 1e3:.1f} ms, "
                             f"budget {self.watchdog.overrun_factor * self.period * 1e3:.1f} ms")
                    break
                if (duration is not None and sample.t >= duration - 1e-9) or \
                        (max_samples is not None and len(rec) >= max_samples):
                    stop_for("done", is_fault=False)
                    break
                if on_status is not None and now - last_status >= self.config.status_every:
                    last_status = now
                    on_status(self._status(rec, compute, now - wall0))
        except KeyboardInterrupt as exc:  # Ctrl-C, or StopRequested from a SIGTERM handler
            stop_for(str(exc) if isinstance(exc, StopRequested) else "interrupted (Ctrl-C)", is_fault=False)
        except LogWriteError as err:  # the spill: the run cannot keep its record
            stop_for(f"record: {err}")
        # the estimator learns from its partly filled block at the end, as replay and
        # estimate_log do at a log's end, so the record's last estimate is theirs
        if len(rec):
            self.estimator.finish()
            rec.put_estimate(rec.last_row(), self.estimator)
        if sink is not None:
            try:
                rec.flush()
            except LogWriteError as err:
                fault, reason = True, f"{reason}; record: {err}"
            sink.close()
        wall = self.clock() - wall0
        last = rec.last_row()
        log_s = float(last[0] + self.period) if last is not None else 0.0
        result = LiveResult(columns=tuple(rec.columns), rows=None if sink else rec.table(),
                            spill=sink.path if sink else None)
        ms = result.column("loop_ms") if len(rec) else np.zeros(0)
        ms = ms[~np.isnan(ms)]  # the samples whose step ran (compute's)
        if not len(ms):
            ms = np.array([np.nan])
        st = self._status(rec, compute, wall)
        stats = {
            "samples": len(rec), "frames_received": frames_in, "frames_sent": self.frames_sent,
            "incomplete_periods": self.assembler.incomplete, "stop_reason": reason, "fault": fault,
            "valves_zeroed": self.zeroed,
            "wall_s": wall, "log_s": log_s, "realtime_factor": log_s / wall if wall > 0 else None,
            "loop_ms_mean": float(np.mean(ms)), "loop_ms_p99": float(np.percentile(ms, 99)),
            "loop_ms_max": float(np.max(ms)), "mass_kg": st["m_hat"], "ci95_kg": st["ci95"],
            "events": st["events"], "observe_only": self.observe_only, "lockstep": self.lockstep,
            "period": self.period, "rig": self.rig.name, "start_time": start_time,
            "controller": getattr(self.controller, "name", None),
        }
        return dataclasses.replace(result, stats=stats)

    # ------------------------------------------------------------------ helpers
    def _estimate(self):
        e = self.estimator
        lo, hi = e.ci95
        return float(e.m_hat), (float(lo), float(hi)), list(e.events)

    def _record(self, rec: TraceRecorder, sample: Sample, u_cmd, u_sent, elapsed):
        row = rec.new_row()
        rec.put_sample(row, sample)
        if u_cmd is not None:
            rec.put(row, "u", u_cmd)
        if u_sent is not None:
            rec.put(row, "usent", u_sent)
        rec.put_estimate(row, self.estimator)
        rec.put(row, "loop_ms", elapsed * 1e3)

    def _status(self, rec, compute, wall) -> dict:
        m, ci, events = self._estimate()
        ms = np.array(compute) * 1e3 if compute else np.array([np.nan])
        last = rec.last_row()
        return {"t": float(last[0]) if last is not None else 0.0, "samples": len(rec),
                "m_hat": m, "ci95": ci, "events": events, "loop_ms_mean": float(np.mean(ms)),
                "loop_ms_max": float(np.max(ms)), "period_ms": self.period * 1e3, "wall_s": wall}


def format_status(st: Mapping[str, Any]) -> str:
    """One status line: time, payload estimate with its interval, loop timing."""
    lo, hi = st["ci95"]
    m = st["m_hat"]
    mass = "m_hat   n/a" if not np.isfinite(m) else f"m_hat {m:6.2f} kg [{lo:6.2f}, {hi:6.2f}]"
    return (f"t {st['t']:8.2f} s  {mass}  loop {st['loop_ms_mean']:5.2f} ms mean "
            f"{st['loop_ms_max']:5.2f} max / {st['period_ms']:.0f} ms  {st['samples']} samples")
