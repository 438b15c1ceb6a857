"""Bare MCAP files through the ``mcap`` library: ROS 2 (CDR) and JSON channels.

Reading streams the file once with CRC validation on (chunk CRCs, and the data-section CRC
when the file has no usable summary), decodes CDR with ``mcap_ros2``'s decoder and JSON with
``json``; the LogMeta comes back from the ``hydrolog`` metadata record.  Writing produces ROS 2
messages per the default map (recipes/maps/ros_default.toml), every other column (m_hat, its
interval, theta_*, excitation, m_true...) as a named std_msgs/Float64 topic and the events on
``/hydrolog/events`` (hydrolog/io/tracetopics.py), stamped on the log's own time base, serialised
with a rosbags typestore and written with ``mcap``'s Writer (zstd chunks with CRCs), so that
Foxglove, PlotJuggler, ``mcap`` and ``rosbags`` open it.
"""

from __future__ import annotations

import json
from pathlib import Path

from hydrolog.errors import HydrologError, LogReadError
from hydrolog.io.channelmap import resolve_map
from hydrolog.io.log import Log
from hydrolog.io.rosmsg import (TopicInfo, log_from_messages, messages_from_log, meta_for_file,
                                wanted_topics)
from hydrolog.io.atomic import atomic_file

META_RECORD = "hydrolog"
SCAN_LIMIT = 64 * 2**20   # bytes: below this, listing scans the messages for per-topic times   # MCAP metadata record name; key "meta" holds the LogMeta JSON


def _open_reader(f, path: Path):
    """A seeking reader with chunk CRCs checked, or, when the file has no summary, a linear one
    that also checks the data-section CRC (mcap's seeking reader would fall back to a linear
    reader without CRC checks)."""
    from mcap.reader import NonSeekingReader, SeekingReader

    limit = max(path.stat().st_size, 1024)
    reader = SeekingReader(f, validate_crcs=True, record_size_limit=limit)
    summary = reader.get_summary()
    if summary is None or not summary.chunk_indexes:
        f.seek(0)
        return NonSeekingReader(f, validate_crcs=True, record_size_limit=limit), summary
    return reader, summary


def _decode(schema, channel, message, decoders):
    enc = channel.message_encoding
    if enc == "json":
        return json.loads(message.data)
    key = channel.id
    if key not in decoders:
        from mcap_ros2.decoder import DecoderFactory

        dec = DecoderFactory().decoder_for(enc, schema)
        if dec is None:
            return None
        decoders[key] = dec
    return decoders[key](message.data)


def mcap_topics(path) -> list[TopicInfo]:
    """Topics, types and counts: from the summary's statistics, or a scan when it has none."""
    path = Path(path)
    counts: dict[int, int] = {}
    first: dict[int, int] = {}
    last: dict[int, int] = {}
    try:
        with open(path, "rb") as f:
            reader, summary = _open_reader(f, path)
            channels = dict(summary.channels) if summary is not None else {}
            schemas = dict(summary.schemas) if summary is not None else {}
            stats = summary.statistics if summary is not None else None
            if stats is not None and summary.chunk_indexes and path.stat().st_size > SCAN_LIMIT:
                counts = dict(stats.channel_message_counts)
                for cid in channels:   # the statistics give one time range for the whole file
                    if counts.get(cid):
                        first[cid], last[cid] = stats.message_start_time, stats.message_end_time
            else:                      # small file: a scan gives each topic its own time range
                for sch, ch, msg in reader.iter_messages(log_time_order=False):
                    channels[ch.id] = ch
                    if sch is not None:
                        schemas[sch.id] = sch
                    counts[ch.id] = counts.get(ch.id, 0) + 1
                    first.setdefault(ch.id, msg.log_time)
                    last[ch.id] = msg.log_time
    except HydrologError:
        raise
    except Exception as err:  # noqa: BLE001 - any library failure on a bad file is a read error
        raise LogReadError(f"{path}: not a readable MCAP file: {type(err).__name__}: {err}") from err
    out = []
    for cid, ch in sorted(channels.items()):
        sch = schemas.get(ch.schema_id)
        typ = sch.name if sch is not None else ch.message_encoding
        out.append(TopicInfo(ch.topic, typ, int(counts.get(cid, 0)),
                             first[cid] / 1e9 if cid in first else None,
                             last[cid] / 1e9 if cid in last else None))
    return out


def read_mcap_log(path, channel_map=None) -> Log:
    """Read a bare .mcap into the canonical Log (map: ros_default unless given)."""
    path = Path(path)
    cmap = resolve_map(channel_map, "ros_default")
    topics = mcap_topics(path)
    want = wanted_topics(cmap, topics) - ({cmap.meta_topic} - {None})
    by_topic: dict[str, list] = {}
    meta_json = None
    issues: list[str] = []
    decoders: dict = {}
    try:
        with open(path, "rb") as f:
            reader, _ = _open_reader(f, path)
            for sch, ch, msg in reader.iter_messages(topics=sorted(want), log_time_order=False):
                m = _decode(sch, ch, msg, decoders)
                if m is None:
                    issues.append(f"{ch.topic}: encoding {ch.message_encoding} not decodable; skipped")
                    want.discard(ch.topic)
                    continue
                by_topic.setdefault(ch.topic, []).append((msg.log_time, m))
            f.seek(0)
            reader, _ = _open_reader(f, path)
            for rec in reader.iter_metadata():
                if rec.name == META_RECORD and "meta" in rec.metadata:
                    meta_json = rec.metadata["meta"]
    except HydrologError:
        raise
    except Exception as err:  # noqa: BLE001
        raise LogReadError(f"{path}: not a readable MCAP file: {type(err).__name__}: {err}") from err
    return log_from_messages(by_topic, topics, cmap, path=path, fmt="mcap", meta_json=meta_json,
                             issues=issues)


def write_mcap_log(log: Log, path, channel_map=None) -> None:
    """Write ``log`` as MCAP with ROS 2 messages per the default map (atomically)."""
    from mcap.well_known import MessageEncoding, SchemaEncoding
    from mcap.writer import CompressionType, Writer
    from rosbags.typesys import Stores, get_typestore

    path = Path(path)
    cmap = resolve_map(channel_map, "ros_default")
    ts = get_typestore(Stores.ROS2_HUMBLE)
    with atomic_file(path) as tmp, open(tmp, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD, enable_crcs=True)
        w.start(profile="ros2", library="hydrolog")
        schema_ids: dict[str, int] = {}
        channel_ids: dict[str, int] = {}
        for topic, typ, stamp, msg in messages_from_log(log, cmap, ts):
            if topic not in channel_ids:
                if typ not in schema_ids:
                    text, _ = ts.generate_msgdef(typ, ros_version=2)
                    schema_ids[typ] = w.register_schema(typ, SchemaEncoding.ROS2, text.encode())
                channel_ids[topic] = w.register_channel(topic, MessageEncoding.CDR, schema_ids[typ])
            w.add_message(channel_ids[topic], log_time=stamp, data=bytes(ts.serialize_cdr(msg, typ)),
                          publish_time=stamp)
        w.add_metadata(META_RECORD, {"meta": meta_for_file(log)})
        w.finish()
