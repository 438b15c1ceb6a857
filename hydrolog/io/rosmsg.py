"""What ROS-like containers share: decoded messages -> channel streams -> Log, and back.

The MCAP reader (mcap library) and the bag reader (rosbags) both hand over decoded messages
grouped by topic; :func:`log_from_messages` maps them to canonical channels with the map's
topics and fields, puts them on one clock (:mod:`hydrolog.io.align`) and builds the Log.
:func:`messages_from_log` is the writers' side: the default-map messages of every row, built
with a rosbags typestore (the writers serialise them with the library of their format).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any, Iterable

import numpy as np

from hydrolog.errors import LogReadError, LogWriteError
from hydrolog.io.align import Stream, assemble, median_spacing
from hydrolog.io.channelmap import DEFAULT_RANGES, ChannelMap, ChannelSpec, channel_kind, map_label
from hydrolog.io.log import MissingChannelsError, Log, LogMeta
from hydrolog.io.tracetopics import FLOAT64, column_of, events_topic, topic_of
from hydrolog.io.roscolumns import TopicSink, extra_labels, field_value, get_field, header_stamp_ns  # noqa: F401

JOINT_STATE = "sensor_msgs/msg/JointState"
FLUID_PRESSURE = "sensor_msgs/msg/FluidPressure"
FLOAT64_ARRAY = "std_msgs/msg/Float64MultiArray"
STRING = "std_msgs/msg/String"

#: message field named in a map -> the message type hydrolog's writers use for it
TYPE_OF_FIELD = {"position": JOINT_STATE, "fluid_pressure": FLUID_PRESSURE, "data": FLOAT64_ARRAY}

#: keys of LogMeta.extra that describe the file read, not the log (writers drop them)
TRANSIENT_EXTRA = ("source_topics",)


@dataclass(frozen=True)
class TopicInfo:
    """A topic (or CAN frame, MAT variable) as a container lists it."""

    name: str
    type: str
    count: int
    t_first: float | None = None   # s since the epoch (or file time)
    t_last: float | None = None

    @property
    def rate(self) -> float | None:
        if self.count > 1 and self.t_first is not None and self.t_last is not None \
                and self.t_last > self.t_first:
            return (self.count - 1) / (self.t_last - self.t_first)
        return None

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "type": self.type, "count": self.count,
                "rate_hz": self.rate, "t_first": self.t_first, "t_last": self.t_last}


def describe_topics(topics: Iterable[TopicInfo]) -> str:
    items = [f"{t.name} ({t.type}, {t.count} msgs)" for t in topics]
    return ", ".join(items) if items else "no topics"


def compact(channels: Iterable[str]) -> str:
    """``['q1', 'q2', 'q3', 'q4', 'ps']`` -> ``'q1-4, ps'``."""
    import re

    groups: dict[str, list[int]] = {}
    order: list[str] = []
    for c in channels:
        m = re.fullmatch(r"([a-z_]+?)(\d+)", c)
        key, num = (m.group(1), int(m.group(2))) if m else (c, None)
        if key not in groups:
            groups[key] = []
            order.append(key)
        if num is not None:
            groups[key].append(num)
    parts = []
    for key in order:
        nums = sorted(groups[key])
        if not nums:
            parts.append(key)
        elif nums == list(range(nums[0], nums[-1] + 1)) and len(nums) > 1:
            parts.append(f"{key}{nums[0]}-{nums[-1]}")
        else:
            parts.extend(f"{key}{n}" for n in nums)
    return ", ".join(parts)


def wanted_topics(cmap: ChannelMap, topics: Iterable[TopicInfo]) -> set[str]:
    """The topics of a file that a reader decodes for ``cmap``: the map's, its extra and meta
    topics, and every column topic under its ``column_topics`` prefix (hydrolog/io/tracetopics.py)."""
    want = set(cmap.topics()) | ({cmap.extra_topic, cmap.meta_topic} - {None})
    if cmap.column_topics:
        want |= {t.name for t in topics if column_of(t.name, cmap.column_topics) is not None}
    return want


def make_sinks(cmap: ChannelMap, msgtypes: dict[str, str], decoder, *, typestore=None,
               ros1: bool = False) -> dict[str, TopicSink]:
    """One :class:`TopicSink` per topic of the map (and the extra topic) that the file holds.

    msgtypes : topic -> message type, for the topics the file has
    decoder : (topic) -> raw bytes -> decoded message, the per-message path
    typestore, ros1 : for the bulk path (None: per message only)
    """
    use_header = cmap.time.source == "header"
    wanted: dict[str, list] = {}
    for spec in cmap.channels:
        if spec.topic:
            wanted.setdefault(spec.topic, [])
            if (spec.field, spec.select) not in wanted[spec.topic]:
                wanted[spec.topic].append((spec.field, spec.select))
    if cmap.extra_topic:
        wanted.setdefault(cmap.extra_topic, [])
    for topic in msgtypes:
        if cmap.column_topics and topic not in wanted and column_of(topic, cmap.column_topics) is not None:
            wanted[topic] = [("data", None)]
    return {topic: TopicSink(topic, msgtypes[topic], w, use_header=use_header, decode=decoder(topic),
                             typestore=typestore, ros1=ros1, extra=topic == cmap.extra_topic)
            for topic, w in wanted.items() if topic in msgtypes}


def log_from_sinks(sinks: dict[str, TopicSink], topics: list[TopicInfo], cmap: ChannelMap, *, path,
                   fmt: str, meta_json: str | None = None, issues: list[str] | None = None,
                   warnings: list[str] | None = None) -> Log:
    """Build the canonical Log from the streamed columns of :func:`make_sinks`.

    topics : everything the file holds (for messages and ``meta.extra["source_topics"]``)
    cmap : the channel map; meta_json : a stored LogMeta, if the file carries one
    warnings : what the reader could not read (a damaged file), for ``meta.warnings``
    """
    issues = list(issues or [])
    have = {t.name for t in topics}
    streams: dict[str, Stream] = {}
    results: dict[str, tuple] = {}

    def columns(topic):
        if topic not in results:
            sink = sinks.get(topic)
            results[topic] = sink.result() if sink is not None else (np.empty(0, np.int64), None)
        return results[topic]

    missing = []
    for spec in cmap.channels:
        if not spec.topic:
            continue
        stamps, vals = columns(spec.topic)
        if not len(stamps):
            missing.append(spec)
            continue
        raw = vals[:, sinks[spec.topic].wanted.index((spec.field, spec.select))]
        if np.all(np.isnan(raw)) and spec.select is not None:
            missing.append(spec)
            continue
        lo, hi = spec.range
        streams[spec.channel] = Stream(spec.channel, stamps, spec.to_si(raw), lo, hi, spec.where())
    results.clear()   # the streams hold what is needed
    req_missing = [s for s in missing if s.required]
    if req_missing or cmap.time.reference not in streams:
        need = req_missing or [s for s in missing if s.channel == cmap.time.reference]
        others = [s for s in missing if not s.required]
        also = (f"; also absent: {compact([s.channel for s in others])} "
                f"({', '.join(dict.fromkeys(s.topic for s in others))})") if others else ""
        raise MissingChannelsError(f"{path}: cannot use this log with map '{cmap.name}': missing channels "
                           f"{compact([s.channel for s in need]) or cmap.time.reference} "
                           f"({', '.join(dict.fromkeys(s.topic for s in need))}){also}; "
                           f"the file has: {describe_topics(topics)}")
    for s in missing:
        why = "not in the file" if s.topic not in have else f"has no element '{s.select}'"
        issues.append(f"map entry {s.channel}: {s.where()}: {why}; channel absent")
    exact_t = None
    sink = sinks.get(cmap.extra_topic) if cmap.extra_topic else None
    ts, _ = sink.result() if sink is not None else (np.empty(0, np.int64), None)
    if len(ts):
        labels, data = sink.extra_table()
        for c, name in enumerate(labels):
            if name == "t":
                exact_t = (ts, data[:, c])
            elif name not in streams:
                lo, hi = DEFAULT_RANGES.get(channel_kind(name), (-np.inf, np.inf))
                streams[name] = Stream(name, ts, data[:, c], lo, hi,
                                       where=f"{cmap.extra_topic} '{name}'")
    for topic, sink in (sinks.items() if cmap.column_topics else ()):
        name = column_of(topic, cmap.column_topics)
        if name is None or sink.wanted != [("data", None)]:
            continue
        ts, vals = sink.result()
        if not len(ts):
            continue
        if name == "t":
            exact_t = (ts, vals[:, 0])
        elif name not in streams:
            lo, hi = DEFAULT_RANGES.get(channel_kind(name), (-np.inf, np.inf))
            streams[name] = Stream(name, ts, vals[:, 0], lo, hi, where=f"{topic} 'data'")
    frame, t0 = assemble(streams, cmap.time.reference, cmap.time.max_gap, ns=True, issues=issues,
                         source=str(path))
    if exact_t is not None:
        # hydrolog's writers carry the exact float64 t beside the ns stamps: use it when it
        # belongs row for row to the reference clock (a synchronous hydrolog log)
        ref_t = np.unique(streams[cmap.time.reference].t)
        ts, tv = exact_t
        order = np.argsort(ts, kind="stable")
        at = np.searchsorted(ts[order], ref_t)
        if len(ts) >= len(ref_t) and np.all(at < len(ts)) and np.array_equal(ts[order][np.minimum(at, len(ts) - 1)], ref_t):
            frame["t"] = tv[order][at]
    meta = LogMeta(start_time=t0, source=str(path), format=fmt, channel_map=map_label(cmap))
    if meta_json:
        try:
            stored = LogMeta.from_dict(json.loads(meta_json))
            meta = LogMeta.from_dict({**stored.to_dict(), "source": str(path), "format": fmt,
                                      "channel_map": meta.channel_map,
                                      "issues": list(stored.issues)})
        except (json.JSONDecodeError, TypeError, AttributeError) as err:
            issues.append(f"stored metadata unreadable ({err}); ignored")
    t = frame["t"].to_numpy()
    extra = {**meta.extra, "source_topics": {x.name: x.type for x in topics}}
    period = meta.sample_period
    if period is None and len(t) > 1:
        period = median_spacing(t)
    meta = LogMeta.from_dict({**meta.to_dict(), "extra": extra, "sample_period": period,
                              "issues": list(meta.issues) + [i for i in issues if i not in meta.issues],
                              "warnings": list(meta.warnings) + list(warnings or [])})
    return Log(frame, meta).validate()


# ------------------------------------------------------------------ writers' side
def _groups(cmap: ChannelMap, columns) -> dict[str, list[ChannelSpec]]:
    out: dict[str, list[ChannelSpec]] = {}
    for s in cmap.channels:
        if s.topic and s.channel in columns:
            out.setdefault(s.topic, []).append(s)
    return out


def meta_json(meta: LogMeta) -> str:
    """The LogMeta a ROS file carries (the MCAP metadata record, the bag's meta topic)."""
    d = meta.to_dict()
    d["extra"] = {k: v for k, v in d["extra"].items() if k not in TRANSIENT_EXTRA}
    return json.dumps(d, default=str)


def messages_from_log(log: Log, cmap: ChannelMap, typestore):
    """Yield (topic, msgtype, stamp_ns, message) for every row, in time order.

    Topics and fields follow ``cmap`` (the ROS default map); the columns it does not place
    (m_true, the estimator's m_hat, m_lo, m_hi, theta_*, excitation, replay's ucmd...) and the
    exact float64 t are one std_msgs/Float64 topic each under ``cmap.column_topics``, and the
    trace's events are std_msgs/String JSON on ``<prefix>/events`` at their own time
    (hydrolog/io/tracetopics.py).  Stamps are the log's own time base, ``start_time + t``.
    """
    return messages_from_frames([log.frame], log.meta, cmap, typestore)


def messages_from_frames(frames: Iterable, meta: LogMeta, cmap: ChannelMap, typestore):
    """:func:`messages_from_log` of the log whose rows are ``frames`` (DataFrames with the same
    columns) one after the other: the same messages, whatever the frames' sizes (a live record
    is written from its spill a block at a time this way, docs/live.md)."""
    T = typestore.types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    ros1 = "seq" in Header.__dataclass_fields__
    prefix = cmap.column_topics
    start = int(round(meta.start_time * 1e9)) if meta.start_time is not None else 0
    events = sorted((e for e in (meta.extra.get("events") or []) if isinstance(e, dict) and "t" in e),
                    key=lambda e: float(e["t"])) if prefix else []
    ev_topic = events_topic(prefix) if prefix else None
    ev_ns = [start + int(round(float(e["t"]) * 1e9)) for e in events]   # as the rows': start + t
    next_ev = 0
    empty = np.empty(0, float)
    k0 = 0
    plan = None
    for frame in frames:
        if plan is None:
            plan = _plan(frame.columns, cmap)
        kinds, extra_cols, col_topics = plan
        plans = [(topic, kind, specs, np.column_stack([s.from_si(frame[s.channel].to_numpy(float)) for s in specs]))
                 for topic, kind, specs in kinds]
        xvals = frame[extra_cols].to_numpy(float) if extra_cols else None
        ns = start + np.round(frame["t"].to_numpy(float) * 1e9).astype(np.int64)
        for k in range(len(frame)):
            st = int(ns[k])
            while next_ev < len(events) and ev_ns[next_ev] <= st:
                yield ev_topic, STRING, ev_ns[next_ev], T[STRING](data=json.dumps(events[next_ev], default=str))
                next_ev += 1
            hkw = {"stamp": Time(sec=st // 1_000_000_000, nanosec=st % 1_000_000_000), "frame_id": ""}
            if ros1:
                hkw["seq"] = k0 + k
            header = Header(**hkw)
            for topic, kind, specs, vals in plans:
                if kind == JOINT_STATE:
                    msg = T[JOINT_STATE](header=header, name=[str(s.select) for s in specs],
                                         position=vals[k].copy(), velocity=empty, effort=empty)
                elif kind == FLUID_PRESSURE:
                    msg = T[FLUID_PRESSURE](header=header, fluid_pressure=float(vals[k, 0]), variance=0.0)
                else:
                    msg = T[FLOAT64_ARRAY](layout=T["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0),
                                           data=vals[k].copy())
                yield topic, kind, st, msg
            if xvals is not None:
                for c, topic in enumerate(col_topics):
                    yield topic, FLOAT64, st, T[FLOAT64](data=float(xvals[k, c]))
        k0 += len(frame)
    for e, at in zip(events[next_ev:], ev_ns[next_ev:]):
        yield ev_topic, STRING, at, T[STRING](data=json.dumps(e, default=str))


def _plan(columns, cmap: ChannelMap):
    """What :func:`messages_from_frames` builds of ``columns``: (topic, kind, specs) per topic
    of the map, the columns the map does not place (``t`` first), and their topics."""
    groups = _groups(cmap, columns)
    placed = {s.channel for g in groups.values() for s in g}
    prefix = cmap.column_topics
    extra_cols = ["t"] + [c for c in columns if c not in placed and c != "t"] if prefix else []
    try:
        col_topics = [topic_of(c, prefix) for c in extra_cols]
    except ValueError as err:
        raise LogWriteError(f"map {cmap.name}: {err}") from err
    kinds = []
    for topic, specs in groups.items():
        kind = {TYPE_OF_FIELD.get(s.field or "") for s in specs}
        if len(kind) != 1 or None in kind:
            raise LogReadError(f"map {cmap.name}: topic {topic} mixes fields the writer cannot build")
        kinds.append((topic, kind.pop(), specs))
    return kinds, extra_cols, col_topics
