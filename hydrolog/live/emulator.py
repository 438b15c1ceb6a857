"""The rig emulator: the simulated plant speaking the rig's DBC on a CAN bus.

Each period the emulator reads the plant's sensors (:meth:`hydrolog.sim.plant.Plant.measure`,
noise and quantization from the seed), sends the sensor frames (angles, chamber pressures,
supply pressure, and the scenario's reference angles, as a rig's trajectory generator would),
then applies the valve command it receives for the next period (zero-order hold) and steps
the plant by one period.

Two pacings:

- real time: one period per 25 ms of wall time; the last command received before the
  period's end is held over the next period (no command: the previous one is held);
- lock-step: the emulator advances one period as soon as it has the command for the
  previous one, so a live loop and the emulator run in step, as fast as they compute
  (faster than real time for the tests and the acceptance run).  No command within
  ``command_timeout`` s of wall time ends the run.  Until the first command arrives the first
  period's frames are sent again every 0.25 s, so a live loop may join after the start (a
  live loop that took longer than that to answer its first sample would see the repeat as a
  second sample: the live side answers in a few ms).

Faults for the safety tests (``Fault(kind, t)``, from ``"kind@t"``): ``silence`` stops sending
at t; ``bad_length`` sends the chamber-pressure frame one byte short at t; ``angle_range``
sends joint 1's angle far beyond its limit at t; ``error_frame`` sends a CAN error frame at t.
"""

from __future__ import annotations

import copy
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Mapping

import numpy as np
import pandas as pd

from hydrolog.errors import ConfigError
from hydrolog.live.adapter import CanCodec, channel_kind, frame_message
from hydrolog.trace import TraceRecorder, block_columns

FAULT_KINDS = ("silence", "bad_length", "angle_range", "error_frame")
#: periods whose reference the emulator evaluates at once
_REF_CHUNK = 1024


@dataclass(frozen=True)
class Fault:
    """An injected fault: ``kind`` (one of FAULT_KINDS) from time ``t`` (s of scenario time)."""

    kind: str
    t: float

    @classmethod
    def parse(cls, text: str) -> "Fault":
        """``"silence@1.5"`` -> Fault("silence", 1.5)."""
        kind, sep, t = text.partition("@")
        kind = kind.strip()
        if kind not in FAULT_KINDS:
            raise ConfigError(f"--fault: unknown kind '{kind}'; known: {', '.join(FAULT_KINDS)}")
        try:
            tt = float(t) if sep else 0.0
        except ValueError:
            raise ConfigError(f"--fault: '{text}' is not KIND@SECONDS") from None
        if not np.isfinite(tt) or tt < 0:
            raise ConfigError(f"--fault: time must be >= 0 s, got {t}")
        return cls(kind, tt)


def _channel_names(n: int) -> tuple[tuple[str, str, str, str], ...]:
    return tuple((f"q{i + 1}", f"pa{i + 1}", f"pb{i + 1}", f"qref{i + 1}") for i in range(n))


_NAMES = {4: _channel_names(4)}


def sensor_values(meas, qref, n: int) -> dict[str, float]:
    """A plant measurement and the reference -> canonical channel values (SI)."""
    names = _NAMES.get(n) or _channel_names(n)
    v = {}
    for i, (kq, ka, kb, kr) in enumerate(names):
        v[kq] = float(meas.q[i])
        v[ka] = float(meas.pa[i])
        v[kb] = float(meas.pb[i])
        v[kr] = float(qref[i])
    v["ps"] = float(meas.ps)
    return v


@dataclass(frozen=True)
class EmulatorResult:
    """What the emulator did, per period.

    t : ndarray (K,), s;  u : ndarray (K, n), V, the command held over [t, t + T)
    m_true : ndarray (K,), kg;  q : ndarray (K, n), rad, the plant's true angles at t
    stats : periods, frames_sent, commands_received, stop_reason, wall_s, realtime_factor,
        late_periods (real time: periods whose frames went out late)
    """

    t: np.ndarray
    u: np.ndarray
    m_true: np.ndarray
    q: np.ndarray
    stats: Mapping[str, Any] = field(default_factory=dict)

    def to_frame(self) -> pd.DataFrame:
        n = self.u.shape[1] if self.u.ndim == 2 else 0
        d = {"t": self.t}
        d.update(zip(block_columns("q", n), self.q.T))
        d.update(zip(block_columns("u", n), self.u.T))
        d["m_true"] = self.m_true
        return pd.DataFrame(d)


class RigEmulator:
    """A simulated rig on a CAN bus.

    Parameters
    ----------
    bus : can.BusABC
    codec : CanCodec (the same DBC as the live side)
    plant : hydrolog.sim.plant.Plant (already reset at the start pose)
    trajectory : object with evaluate(t) -> (q, qd, qdd), each (N, n) rad (a scenario's P2P)
    load : object with mass_at(t) -> kg (a scenario's LoadSchedule)
    period : float, s
    seed : int or None, sensor noise seed (None: exact readings)
    lockstep : bool
    command_timeout : float, s of wall time to wait for a command in lock-step
    startup_timeout : float, s of wall time to wait for the first command (a live loop to join)
    faults : iterable of Fault
    """

    def __init__(self, bus, codec: CanCodec, plant, trajectory, load, period: float, *, seed: int | None = 0,
                 lockstep: bool = True, command_timeout: float = 2.0, startup_timeout: float = 30.0,
                 faults: Iterable[Fault] = (), clock: Callable[[], float] = time.perf_counter):
        self.bus = bus
        self.codec = codec
        self.plant = plant
        self.trajectory = trajectory
        self.load = load
        self.period = float(period)
        self.seed = seed
        self.lockstep = lockstep
        self.command_timeout = command_timeout
        self.startup_timeout = startup_timeout
        self.faults = tuple(faults)
        self.clock = clock
        self.resend_interval = 0.25  # s of wall time, lock-step start-up only
        self.n = codec.n
        self.ready = threading.Event()  # set once the emulator listens (for in-process runs)
        self._messages: dict[int, Any] = {}  # the sensor frames' can.Message by frame id (_frames)

    @classmethod
    def from_scenario(cls, bus, codec, rig, scenario, *, load_mass=None, load_schedule=None, rig_seed=None,
                      seed=0, ideal=False, **kw) -> "RigEmulator":
        """The emulator of ``scenario`` on the lab's rig (``rig_seed`` None) or another seed."""
        from hydrolog.sim import resolve_schedule
        from hydrolog.sim.perturb import LAB_RIG_SEED, nominal_rig, perturb_rig
        from hydrolog.sim.plant import Plant
        from hydrolog.sim.scenario import validate_scenario

        validate_scenario(scenario, rig)  # the reference must stay inside the joints and strokes
        load = resolve_schedule(scenario, load_mass, load_schedule)
        physical = nominal_rig(rig) if ideal else perturb_rig(rig, LAB_RIG_SEED if rig_seed is None else rig_seed)
        q0 = scenario.trajectory.evaluate(np.array([0.0]))[0][0]
        plant = Plant(physical, float(load.mass_at(0.0)), payload_radius=scenario.payload_radius,
                      ideal=ideal, q0=q0)
        return cls(bus, codec, plant, scenario.trajectory, load, rig.sample_time,
                   seed=None if ideal else seed, **kw)

    # ------------------------------------------------------------------ frames
    def _frames(self, values: dict[str, float], t: float):
        """(frames, silent): this period's sensor frames with the active faults applied, and
        whether the rig has fallen silent."""
        import can

        active = {f.kind for f in self.faults if t >= f.t - 1e-9}
        if "silence" in active:
            return [], True
        if "angle_range" in active:
            j = self.plant.rig.joints[0]
            values = dict(values, q1=j.q_max + 0.5)
        frames = []
        for fid, data in self.codec.encode_sensors(values):
            if "bad_length" in active and any(channel_kind(r.channel) in ("pa", "pb")
                                              for r in self.codec.routes
                                              if r.message == self.codec.message_name(fid)):
                data = data[:-1]
            # one Message per frame id, its payload rewritten each period: the bus sends copies
            msg = self._messages.get(fid)
            if msg is None or len(msg.data) != len(data):
                msg = frame_message(fid, data, extended=fid > 0x7FF)
                self._messages[fid] = msg
            else:
                msg.data[:] = data
            frames.append(msg)
        if "error_frame" in active:
            frames.insert(0, can.Message(is_error_frame=True, arbitration_id=0, data=b""))
        return frames, False

    def _poll_command(self):
        """The first valve command already queued on the bus (decoded, V), or None; never waits."""
        while (msg := self.bus.recv(timeout=0.0)) is not None:
            if not msg.is_error_frame and self.codec.is_command(msg.arbitration_id):
                self.commands += 1
                return self.codec.decode_command(bytes(msg.data))
        return None

    def _wait_command(self, deadline: float, stop, resend=None):
        """The last valve command received before ``deadline`` (wall s), or None.

        ``resend`` : frames to send again every ``resend_interval`` s while no command came
        (lock-step start-up: a live loop that opened the bus after the first frames went out
        still gets a first sample).
        """
        u = None
        next_resend = self.clock() + self.resend_interval
        while True:
            now = self.clock()
            left = deadline - now
            if stop is not None and stop.is_set():
                # asked to stop: still apply what is already queued (the live side's last frame,
                # 0 V after a fault, was sent before it returned)
                if self.lockstep:
                    return self._poll_command()
                while (got := self._poll_command()) is not None:
                    u = got
                return u
            if left <= 0:
                return u
            if resend and now >= next_resend:
                for f in resend:
                    self.bus.send(f)
                next_resend = now + self.resend_interval
                left = min(left, self.resend_interval)
            msg = self.bus.recv(timeout=min(left, 0.05, max(next_resend - now, 1e-4) if resend else 0.05))
            if msg is None or msg.is_error_frame or not self.codec.is_command(msg.arbitration_id):
                continue
            u = self.codec.decode_command(bytes(msg.data))
            self.commands += 1
            if self.lockstep:
                return u

    # ------------------------------------------------------------------ one period
    def warm_up(self) -> None:
        """Step a copy of the plant once: its compiled substep is loaded from numba's cache (or
        compiled, on the first run after an install) before any clock runs."""
        copy.deepcopy(self.plant).step(np.zeros(self.n), self.period)

    def _start(self, duration: float) -> None:
        """A run's state: the noise stream, the record, the command held (0 V), the counters."""
        # the simulator's noise stream for this seed (hydrolog.sim.simulate draws from [seed, 1])
        self._rng = None if self.seed is None else np.random.default_rng([int(self.seed), 1])
        self._K = int(round(duration / self.period))
        # t, u, m_true, q per period: 80 bytes a period at 4 joints, in chunks (hydrolog.trace)
        self._record = TraceRecorder(("t", "q", "u", "m_true"), self.n)
        self._u = np.zeros(self.n)
        self.commands = 0
        self._sent = 0
        self._late = 0
        self._reason = "done"
        self._partner_silent = False  # lock-step ended because the live side stopped commanding
        self._silent = False
        self._k = 0
        self.warm_up()
        self._wall0 = self.clock()

    def _send_period(self, k: int) -> list:
        """Period k's sensor frames (load, measurement, reference; faults applied), sent on the
        bus; sets ``_silent`` when the rig has fallen silent.  Returns the frames sent."""
        T = self.period
        if k % _REF_CHUNK == 0:  # reference and payload of the next periods at once (same numbers)
            tk = np.arange(k, min(k + _REF_CHUNK, self._K)) * T
            self._refs = self.trajectory.evaluate(tk)[0]
            self._masses = np.asarray(self.load.mass_at(tk), float)
        self.plant.set_load(float(self._masses[k % _REF_CHUNK]))
        meas = self.plant.measure(self._rng)
        frames, self._silent = self._frames(sensor_values(meas, self._refs[k % _REF_CHUNK], self.n), k * T)
        for f in frames:
            self.bus.send(f)
            self._sent += 1
        return frames

    def _keep(self, k: int) -> None:
        """Period k's record: the command held over [t, t + T), the payload, the true angles."""
        rec = self._record
        row = rec.new_row()
        rec.put(row, "t", k * self.period)
        rec.put(row, "u", self._u)
        rec.put(row, "m_true", self.plant.load_mass)
        rec.put(row, "q", self.plant.state.q)

    def _apply(self, u) -> None:
        """Hold ``u`` over the current period: record it, step the plant, go to the next period."""
        self._u = u
        self._keep(self._k)
        self.plant.step(u, self.period)
        self._k += 1

    def _result(self) -> EmulatorResult:
        wall = self.clock() - self._wall0
        rec = self._record
        sim_s = len(rec) * self.period
        stats = {"periods": len(rec), "frames_sent": self._sent, "commands_received": self.commands,
                 "stop_reason": self._reason, "wall_s": wall,
                 "realtime_factor": sim_s / wall if wall > 0 else None, "late_periods": self._late,
                 "lockstep": self.lockstep, "partner_silent": self._partner_silent}
        tab, sl = rec.table(), rec.slices
        return EmulatorResult(t=tab[:, 0].copy(), u=tab[:, sl["u"]].copy(), m_true=tab[:, sl["m_true"]][:, 0].copy(),
                              q=tab[:, sl["q"]].copy(), stats=stats)

    # ------------------------------------------------------------------ run in its own thread
    def run(self, duration: float, stop=None) -> EmulatorResult:
        """Emulate ``duration`` s (or until ``stop`` is set / no command in lock-step)."""
        T = self.period
        self._start(duration)
        wall0 = self._wall0
        self.ready.set()
        for k in range(self._K):
            if stop is not None and stop.is_set():
                self._reason = "stopped"
                break
            if not self.lockstep:
                ahead = wall0 + k * T - self.clock()
                if ahead > 0:
                    time.sleep(ahead)
                elif ahead < -0.5 * T:
                    self._late += 1
            frames = self._send_period(k)
            wait = self.startup_timeout if self.commands == 0 else self.command_timeout
            deadline = self.clock() + (wait if self.lockstep else max(0.0, wall0 + (k + 1) * T - self.clock()))
            if self._silent:
                # a silent rig stops talking; it still applies what it hears, then ends
                got = self._wait_command(self.clock() + self.command_timeout, stop)
                if got is not None:
                    self._u = got
                self._reason = "silent (fault injected)"
                self._keep(k)
                break
            got = self._wait_command(deadline, stop,
                                     resend=frames if self.lockstep and self.commands == 0 else None)
            if got is None and self.lockstep:
                self._partner_silent = not (stop is not None and stop.is_set())
                self._reason = f"no valve command within {wait:g} s" if self._partner_silent else "stopped"
                self._keep(k)
                break
            self._apply(self._u if got is None else got)
        return self._result()

    # ------------------------------------------------------------------ lock-step in the caller's thread
    def begin(self, duration: float) -> None:
        """Lock-step driven from the live loop's own thread (:meth:`advance`, :meth:`end`):
        the run's state, and period 0's frames on the bus."""
        self.lockstep = True
        self._start(duration)
        if self._K > 0:
            self._send_period(0)

    def advance(self) -> bool:
        """Apply the valve command already on the bus, if one is, and send the next period's
        frames: True when the emulator moved on a period.  Never waits."""
        if self._silent or self._k >= self._K:
            return False
        u = self._poll_command()
        if u is None:
            return False
        self._apply(u)
        if self._k < self._K:
            self._send_period(self._k)
        return True

    def end(self) -> EmulatorResult:
        """The live side stopped: apply a command still queued (the last one, or 0 V after a
        fault, went out before the loop returned), as :meth:`run` does when asked to stop."""
        if self._k < self._K:
            u = self._poll_command()
            if self._silent:
                if u is not None:
                    self._u = u
                self._keep(self._k)
                self._reason = "silent (fault injected)"
            elif u is not None:
                self._apply(u)
                self._reason = "done" if self._k >= self._K else "stopped"
            else:
                self._keep(self._k)
                self._reason = "stopped"
        return self._result()
