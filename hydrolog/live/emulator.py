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
from hydrolog.live.adapter import CanCodec, FrameData, channel_kind
from hydrolog.trace import block_columns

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
                msg = can.Message(arbitration_id=fid, data=FrameData(data), is_extended_id=fid > 0x7FF)
                self._messages[fid] = msg
            else:
                msg.data[:] = data
            frames.append(msg)
        if "error_frame" in active:
            frames.insert(0, can.Message(is_error_frame=True, arbitration_id=0, data=b""))
        return frames, False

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
                while (msg := self.bus.recv(timeout=0.0)) is not None:
                    if not msg.is_error_frame and self.codec.is_command(msg.arbitration_id):
                        u = self.codec.decode_command(bytes(msg.data))
                        self.commands += 1
                        if self.lockstep:
                            break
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

    # ------------------------------------------------------------------ run
    def warm_up(self) -> None:
        """Step a copy of the plant once: its compiled substep is loaded from numba's cache (or
        compiled, on the first run after an install) before any clock runs."""
        copy.deepcopy(self.plant).step(np.zeros(self.n), self.period)

    def run(self, duration: float, stop=None) -> EmulatorResult:
        """Emulate ``duration`` s (or until ``stop`` is set / no command in lock-step)."""
        # the simulator's noise stream for this seed (hydrolog.sim.simulate draws from [seed, 1])
        rng = None if self.seed is None else np.random.default_rng([int(self.seed), 1])
        T = self.period
        K = int(round(duration / T))
        ts, us, ms, qs = [], [], [], []
        u = np.zeros(self.n)
        self.commands = 0
        sent = 0
        late = 0
        reason = "done"
        partner_silent = False  # lock-step ended because the live side stopped commanding
        self.warm_up()
        wall0 = self.clock()
        self.ready.set()
        for k in range(K):
            if stop is not None and stop.is_set():
                reason = "stopped"
                break
            t = k * T
            if not self.lockstep:
                ahead = wall0 + k * T - self.clock()
                if ahead > 0:
                    time.sleep(ahead)
                elif ahead < -0.5 * T:
                    late += 1
            if k % _REF_CHUNK == 0:  # reference and payload of the next periods at once (same numbers)
                tk = np.arange(k, min(k + _REF_CHUNK, K)) * T
                refs = self.trajectory.evaluate(tk)[0]
                masses = np.asarray(self.load.mass_at(tk), float)
            self.plant.set_load(float(masses[k % _REF_CHUNK]))
            meas = self.plant.measure(rng)
            qref = refs[k % _REF_CHUNK]
            frames, silent = self._frames(sensor_values(meas, qref, self.n), t)
            for f in frames:
                self.bus.send(f)
                sent += 1
            wait = self.startup_timeout if self.commands == 0 else self.command_timeout
            deadline = self.clock() + (wait if self.lockstep else max(0.0, wall0 + (k + 1) * T - self.clock()))
            def keep():  # the period's record: the command held over [t, t + T)
                ts.append(t), us.append(u.copy()), ms.append(self.plant.load_mass)
                qs.append(self.plant.state.q.copy())

            if silent:
                # a silent rig stops talking; it still applies what it hears, then ends
                got = self._wait_command(self.clock() + self.command_timeout, stop)
                if got is not None:
                    u = got
                reason = "silent (fault injected)"
                keep()
                break
            got = self._wait_command(deadline, stop,
                                     resend=frames if self.lockstep and self.commands == 0 else None)
            if got is None and self.lockstep:
                partner_silent = not (stop is not None and stop.is_set())
                reason = f"no valve command within {wait:g} s" if partner_silent else "stopped"
                keep()
                break
            if got is not None:
                u = got
            keep()
            self.plant.step(u, T)
        wall = self.clock() - wall0
        n = self.n
        t_arr = np.array(ts)
        sim_s = len(ts) * T
        stats = {"periods": len(ts), "frames_sent": sent, "commands_received": self.commands,
                 "stop_reason": reason, "wall_s": wall,
                 "realtime_factor": sim_s / wall if wall > 0 else None, "late_periods": late,
                 "lockstep": self.lockstep, "partner_silent": partner_silent}
        return EmulatorResult(t=t_arr, u=np.array(us).reshape(-1, n), m_true=np.array(ms),
                              q=np.array(qs).reshape(-1, n), stats=stats)
