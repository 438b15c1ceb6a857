"""CAN frames <-> hydrolog samples, through cantools and the rig's DBC.

The DBC is the whole description of the bus: which frames carry which signals, at which
scaling.  A *route* ties one DBC signal to one canonical channel (``q1``, ``pa3``, ``ps``,
``qref2``, ``u4``) with its conversion to SI.  Routes come from the one CAN resolver that the
CAN log reader uses too (:mod:`hydrolog.io.canmap`): from a channel map's ``message``/``signal``
entries when one is given, else from the signal names themselves (a signal named like a
canonical channel, in the unit its DBC entry states).

Sensor frames are the messages that carry ``q``, ``pa``, ``pb``, ``ps`` or ``qref``; the
command frame is the message that carries ``u1..un``.  One sample is assembled per period,
once every sensor frame of that period is in (:func:`assemble_sample`,
:class:`SampleAssembler`).  What the controller sees is the decoded (scaled) value, so a
recorded live log replays to the same commands.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Iterable, Mapping

import can
import numpy as np

from hydrolog.errors import ConfigError, LiveError
from hydrolog.io.canmap import Route, load_dbc, routes_from_dbc, routes_from_map  # noqa: F401 - the one resolver
from hydrolog.io.channelmap import channel_kind, to_si
from hydrolog.live.frames import FrameLayout
from hydrolog.step import Sample

SENSOR_KINDS = ("q", "pa", "pb", "ps", "qref")
_NAN = float("nan")


class FrameMessage(can.Message):
    """A python-can Message whose deep copy is python-can's own ``Message.__deepcopy__`` without
    its two nested generic deep copies: the payload copied as a bytearray, the channel kept when
    it is None, a str or an int (immutable; anything else is deep-copied as python-can does).
    python-can's virtual bus deep-copies every message once per receiver, and the generic deep
    copy of the payload and the channel cost more than encoding the frame."""

    __slots__ = ()

    def __deepcopy__(self, memo):
        ch = self.channel
        return can.Message(timestamp=self.timestamp, arbitration_id=self.arbitration_id,
                           is_extended_id=self.is_extended_id, is_remote_frame=self.is_remote_frame,
                           is_error_frame=self.is_error_frame,
                           channel=ch if ch is None or type(ch) in (str, int) else copy.deepcopy(ch, memo),
                           dlc=self.dlc, data=bytearray(self.data), is_fd=self.is_fd, is_rx=self.is_rx,
                           bitrate_switch=self.bitrate_switch, error_state_indicator=self.error_state_indicator)


def frame_message(frame_id: int, data, extended: bool) -> FrameMessage:
    """The data frame ``frame_id`` (29-bit id when ``extended``) carrying ``data``."""
    return FrameMessage(arbitration_id=frame_id, data=bytearray(data), is_extended_id=extended)


class FrameError(LiveError):
    """A frame that cannot be decoded (wrong length, bad content)."""


class CanCodec:
    """The DBC as the live loop needs it: decode sensor frames, encode valve commands.

    Parameters
    ----------
    db : cantools Database
    n : int, number of joints
    routes : list of Route, or None to route by signal name
    source : str, the DBC's path, for messages
    """

    def __init__(self, db, n: int = 4, routes: Iterable[Route] | None = None, source: str = ""):
        self.db = db
        self.n = n
        self.source = source or "DBC"
        self.routes = list(routes) if routes is not None else routes_from_dbc(db, n)
        by_channel = {r.channel: r for r in self.routes}
        need = [f"{k}{i}" for k in ("q", "pa", "pb") for i in range(1, n + 1)]
        missing = [c for c in need if c not in by_channel]
        if missing:
            raise ConfigError(f"{self.source}: no DBC signal for {', '.join(missing)} "
                              f"(a signal named like the channel, or a map entry)")
        u_routes = [by_channel.get(f"u{i}") for i in range(1, n + 1)]
        if any(r is None for r in u_routes):
            raise ConfigError(f"{self.source}: no DBC signal for the valve commands u1..u{n}")
        cmd_msgs = {r.message for r in u_routes}
        if len(cmd_msgs) != 1:
            raise ConfigError(f"{self.source}: valve commands u1..u{n} must sit in one message, "
                              f"found {', '.join(sorted(cmd_msgs))}")
        self.command = db.get_message_by_name(cmd_msgs.pop())
        self._u_routes = u_routes
        # sensor messages: every message that carries a sensor channel, keyed by frame id
        self._by_message: dict[str, list[Route]] = {}
        for r in self.routes:
            self._by_message.setdefault(r.message, []).append(r)
        self.sensor_ids: frozenset[int] = frozenset(
            db.get_message_by_name(m).frame_id for m, rs in self._by_message.items()
            if any(channel_kind(r.channel) in SENSOR_KINDS for r in rs))
        #: sensor frames that carry only the reference (optional when only observing)
        self.reference_ids: frozenset[int] = frozenset(
            db.get_message_by_name(m).frame_id for m, rs in self._by_message.items()
            if rs and all(channel_kind(r.channel) == "qref" for r in rs))
        self._id_routes = {db.get_message_by_name(m).frame_id: (db.get_message_by_name(m), rs)
                           for m, rs in self._by_message.items()}
        # the per-frame fast path (hydrolog.live.frames; None: cantools itself) and, per frame
        # id, where each route's signal sits in the layout's values
        self._layouts = {fid: FrameLayout.of(msg) for fid, (msg, _) in self._id_routes.items()}
        self._fast_routes = {fid: [(r.channel, lay.names.index(r.signal), r.scale, r.offset, r.factor)
                                   for r in self._id_routes[fid][1]]
                             for fid, lay in self._layouts.items() if lay is not None}
        self._command_layout = self._layouts.get(self.command.frame_id)
        # per sensor frame (by id), for encode_sensors: the message, its layout, and per signal
        # in the message's order the route that fills it (None: left at 0) with its DBC range
        self._sensor_plan = []
        for fid in sorted(self.sensor_ids):
            msg, rs = self._id_routes[fid]
            by_signal = {r.signal: r for r in rs}
            plan = []
            for g in msg.signals:
                plan.append((by_signal.get(g.name), -np.inf if g.minimum is None else g.minimum,
                             np.inf if g.maximum is None else g.maximum))
            self._sensor_plan.append((fid, msg, self._layouts[fid], tuple(g.name for g in msg.signals), plan))
        self.channels: tuple[str, ...] = tuple(sorted(
            {r.channel for r in self.routes if channel_kind(r.channel) in SENSOR_KINDS}))
        self.has_qref = all(f"qref{i}" in by_channel for i in range(1, n + 1))
        self.has_ps = "ps" in by_channel

    @classmethod
    def from_dbc(cls, path, n: int = 4, channel_map=None) -> "CanCodec":
        """Load a DBC file (errors are ConfigErrors naming the file: hydrolog.io.canmap)."""
        path = Path(path)
        db = load_dbc(path)
        routes = routes_from_map(channel_map, db, path) if channel_map is not None else None
        return cls(db, n=n, routes=routes, source=str(path))

    # ---------------------------------------------------------------- decode
    def knows(self, frame_id: int) -> bool:
        return frame_id in self._id_routes

    def is_command(self, frame_id: int) -> bool:
        return frame_id == self.command.frame_id

    def decode(self, frame_id: int, data: bytes) -> dict[str, float]:
        """Decode one frame into canonical channels in SI units.

        Raises
        ------
        FrameError
            The frame's length is not the DBC's, or cantools cannot decode it.
        """
        msg, routes = self._id_routes[frame_id]
        if len(data) != msg.length:
            raise FrameError(f"frame {msg.name} (0x{frame_id:X}) has {len(data)} bytes, "
                             f"the DBC says {msg.length}")
        layout = self._layouts[frame_id]
        if layout is not None:
            values = layout.decode(data)
            out = {}
            for channel, i, scale, offset, factor in self._fast_routes[frame_id]:
                v = values[i]  # Route.to_si, as below
                out[channel] = to_si(float(v), scale, offset, factor) if isinstance(v, (int, float)) else _NAN
            return out
        try:
            raw = msg.decode(bytes(data), decode_choices=True, scaling=True)
        except Exception as err:  # cantools.database.errors.DecodeError and friends
            raise FrameError(f"frame {msg.name} (0x{frame_id:X}) cannot be decoded: {err}") from err
        # a named raw value (the DBC's VAL_ "NaN" of a sensor dropout) is no number: NaN
        return {r.channel: (r.to_si(float(raw[r.signal])) if isinstance(raw[r.signal], (int, float))
                            else float("nan")) for r in routes}

    # ---------------------------------------------------------------- encode
    def encode_command(self, u) -> bytes:
        """Valve voltages u (n,) V -> the command frame's payload (DBC scaling, rounded)."""
        values = {s.name: 0.0 for s in self.command.signals}
        for r, ui in zip(self._u_routes, np.asarray(u, float)):
            values[r.signal] = r.from_si(float(ui))
        lay = self._command_layout
        if lay is not None:
            data = lay.encode([values[name] for name in lay.names], strict=True)
            if data is not None:
                return data
        try:
            return self.command.encode(values, scaling=True, padding=True, strict=True)
        except Exception as err:  # cantools EncodeError: value outside the DBC's range
            raise LiveError(f"{self.source}: cannot encode valve command {list(np.round(u, 4))}: {err}") from err

    def decode_command(self, data: bytes) -> np.ndarray:
        """The command frame's payload -> u (n,) V, as the valve receives it."""
        d = self.decode(self.command.frame_id, data)
        return np.array([d[f"u{i}"] for i in range(1, self.n + 1)])

    def encode_sensors(self, values: Mapping[str, float]) -> list[tuple[int, bytes]]:
        """Canonical SI values -> [(frame_id, payload)] of every sensor frame (the emulator's side).

        Values are clipped into each signal's DBC range, as a sensor's output saturates.
        """
        out = []
        for fid, msg, lay, names, plan in self._sensor_plan:
            d = [0.0 if r is None or r.channel not in values else min(max(r.from_si(float(values[r.channel])), lo), hi)
                 for r, lo, hi in plan]
            data = None if lay is None else lay.encode(d, strict=False)
            if data is None:
                data = msg.encode(dict(zip(names, d)), scaling=True, padding=True, strict=False)
            out.append((fid, data))
        return out

    def message_name(self, frame_id: int) -> str:
        return self._id_routes[frame_id][0].name


def assemble_sample(values: Mapping[str, float], n: int, t: float) -> Sample:
    """One period's decoded values -> a :class:`Sample` (textbook form).

    Parameters
    ----------
    values : mapping channel -> SI value, holding q1..qn, pa1..pan, pb1..pbn, and optionally
        ps and qref1..qrefn
    n : int, joints
    t : float, s, the period's time

    Returns
    -------
    Sample with q, pa, pb, qref of shape (n,) (rad, Pa, Pa, rad); qref is q when the bus
    carries no reference (observe-only on a rig that does not send one).
    """
    col = lambda k: np.array([values[f"{k}{i}"] for i in range(1, n + 1)], dtype=float)  # noqa: E731
    q = col("q")
    qref = col("qref") if f"qref{n}" in values else q.copy()
    ps = values.get("ps")
    return Sample(t=float(t), q=q, pa=col("pa"), pb=col("pb"), qref=qref,
                  ps=None if ps is None else float(ps))


class SampleAssembler:
    """Collects one period's sensor frames and hands out one Sample per period.

    A period is complete when every required sensor frame of the DBC is in (all of them;
    when only observing, the reference frames are optional: their latest values join).  A frame that arrives a
    second time before its period is complete means the period lost a frame: the incomplete
    period is dropped (counted in ``incomplete``) and a new one starts with that frame.

    Time: ``t = k * period``.  With ``clock="count"`` (lock-step) k counts complete periods;
    with ``clock="timestamp"`` k also skips the periods in which nothing arrived (from the
    receive time of each period's first frame), so a lost period keeps the clock right.
    """

    def __init__(self, codec: CanCodec, period: float, clock: str = "count", require_reference: bool = True):
        if clock not in ("count", "timestamp"):
            raise ConfigError(f"unknown sample clock '{clock}' (count or timestamp)")
        self.codec = codec
        self.period = period
        self.clock = clock
        self.required = codec.sensor_ids if require_reference else codec.sensor_ids - codec.reference_ids
        self.reset()

    def reset(self) -> None:
        self.k = -1
        self.incomplete = 0
        self._pending: dict[int, dict[str, float]] = {}
        self._first_ts: float | None = None
        self._prev_ts: float | None = None
        self._optional: dict[str, float] = {}

    def push(self, frame_id: int, values: Mapping[str, float], timestamp: float = 0.0) -> Sample | None:
        """Add one decoded sensor frame; return the Sample when its period is complete."""
        if frame_id not in self.required:
            self._optional.update(values)  # the latest optional values join the next sample
            return None
        if frame_id in self._pending:
            self.incomplete += 1
            self._pending = {}
            if self.clock == "count":
                self.k += 1  # the lost period still took its time
        if not self._pending:
            self._first_ts = timestamp
        self._pending[frame_id] = dict(values)
        if len(self._pending) < len(self.required):
            return None
        if self.clock == "timestamp" and self._prev_ts is not None:
            self.k += max(1, int(round((self._first_ts - self._prev_ts) / self.period)))
        else:
            self.k += 1
        self._prev_ts = self._first_ts
        merged: dict[str, float] = dict(self._optional)
        for fid in sorted(self._pending):
            merged.update(self._pending[fid])
        self._pending = {}
        return assemble_sample(merged, self.codec.n, self.k * self.period)
