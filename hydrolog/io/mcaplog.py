"""Bare MCAP files through the ``mcap`` library: ROS 2 (CDR) and JSON channels.

Reading streams the file once with the library's StreamReader, CRCs checked (each chunk's,
and the data section's), and decodes only the map's topics, straight into columns
(:mod:`hydrolog.io.roscolumns`: rosbags' CDR deserializer from the file's own schemas, a bulk
path for fixed-layout messages; JSON channels with ``json``; ``mcap_ros2`` for schemas rosbags
cannot parse).  A file cut short (no footer, as after a power loss) gives the messages of its
complete chunks and a warning saying up to when (docs/reading.md).  The LogMeta comes back
from the ``hydrolog`` metadata record.  Writing produces ROS 2
messages per the default map (recipes/maps/ros_default.toml), every other column (m_hat, its
interval, theta_*, excitation, m_true...) as a named std_msgs/Float64 topic and the events on
``/hydrolog/events`` (hydrolog/io/tracetopics.py), stamped on the log's own time base, serialised
with a rosbags typestore and written with ``mcap``'s Writer (zstd chunks with CRCs), so that
Foxglove, PlotJuggler, ``mcap`` and ``rosbags`` open it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hydrolog.errors import HydrologError, LogReadError
from hydrolog.io.channelmap import resolve_map
from hydrolog.io.log import Log, LogMeta
from hydrolog.io.rosmsg import (TopicInfo, log_from_sinks, make_sinks, messages_from_frames, meta_json,
                                wanted_topics)
from hydrolog.io.atomic import atomic_file

META_RECORD = "hydrolog"   # MCAP metadata record name; key "meta" holds the LogMeta JSON


class _Damaged(Exception):
    """A complete record that does not decode (chunk CRC, decompression): never a cut."""


@dataclass
class _Scan:
    """What one pass over an MCAP file found (records through the mcap library)."""

    schemas: dict = field(default_factory=dict)
    channels: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)       # channel id -> [count, first ns, last ns]
    meta_json: str | None = None
    chunks: int = 0
    data_end: bool = False                          # the data section ended (all messages there)
    cut: str | None = None                          # how the file ends early, if it does

    def topics(self) -> list[TopicInfo]:
        out = []
        for cid, ch in sorted(self.channels.items()):
            sch = self.schemas.get(ch.schema_id)
            n, t0, t1 = self.stats.get(cid, (0, None, None))
            out.append(TopicInfo(ch.topic, sch.name if sch is not None else ch.message_encoding, int(n),
                                 t0 / 1e9 if t0 is not None else None, t1 / 1e9 if t1 is not None else None))
        return out


def _walk_chunk(data: bytes):
    """The records of one decompressed chunk: message records as numpy columns (positions,
    channel ids, log times, record lengths; file order) and the (opcode, position, length) of
    schema and channel records; None when the chunk holds another record kind or its records
    do not end at its end (the caller lets the mcap library split it then).  A test checks it
    against the library's own split (``breakup_chunk``) on every MCAP fixture."""
    import struct

    head = struct.Struct("<BQ").unpack_from
    n = len(data)
    pos = 0
    found = []
    others = []
    add = found.append
    while pos + 9 <= n:
        op, length = head(data, pos)
        if op == 5 and length >= 22:
            add(pos)
        elif op in (3, 4):
            others.append((op, pos, length))
        else:
            return None
        pos += 9 + length
    if pos != n:
        return None
    a = np.frombuffer(data, np.uint8)
    p = np.asarray(found, np.int64)
    if not len(p):
        z = np.empty(0, np.int64)
        return z, z, z, z, others
    rows = np.lib.stride_tricks.sliding_window_view(a, 8)   # row i: bytes i..i+7 (a view)

    def gather(off, width, dt):
        return rows[p + off][:, :width].copy().view(dt)[:, 0]

    return (p, gather(9, 2, "<u2").astype(np.int64), gather(15, 8, "<u8").astype(np.int64),
            gather(1, 8, "<u8").astype(np.int64), others)


def _chunk_record(data: bytes, op: int, pos: int, length: int):
    """A schema or channel record inside a chunk, parsed by the mcap library."""
    from io import BytesIO

    from mcap.data_stream import ReadDataStream
    from mcap.records import Channel, Schema

    stream = ReadDataStream(BytesIO(data[pos + 9:pos + 9 + length]))
    return (Schema if op == 3 else Channel).read(stream)


def _deliver(data: bytes, walked, message, blocks) -> None:
    """Hand each channel's messages of a walked chunk over: a whole (N, L) block to ``blocks``
    consumers when they are all of one length, else one by one to ``message``."""
    p, cid, lt, length, _ = walked
    a = np.frombuffer(data, np.uint8)
    for c in np.unique(cid):
        sel = np.flatnonzero(cid == c)
        c = int(c)
        lens = length[sel]
        if c in blocks and len(sel) and (lens == lens[0]).all():
            width = int(lens[0]) - 22
            block = np.lib.stride_tricks.sliding_window_view(a, width)[p[sel] + 31] if width \
                else np.zeros((len(sel), 0), np.uint8)
            blocks[c](lt[sel], block)
        else:
            for k in sel:
                message(c, int(lt[k]), data[p[k] + 31:p[k] + 9 + length[k]])


def _stream_reader():
    from mcap.opcode import Opcode
    from mcap.stream_reader import StreamReader

    class Reader(StreamReader):
        """The library's StreamReader, skipping the message index records that follow each chunk
        (the walk does not need them; the library parses each entry in Python)."""

        def _read_record(self, opcode, length):
            if opcode == Opcode.MESSAGE_INDEX:
                self._stream.read(length)
                return None
            return super()._read_record(opcode, length)

    return Reader


def scan_records(path: Path, on_channel=None) -> _Scan:
    """One pass over ``path`` with the mcap library's StreamReader (chunks CRC-checked, the data
    section's CRC checked when the file has one).  ``on_channel(schema, channel)`` returns the
    sink of a channel's messages (a :class:`~hydrolog.io.roscolumns.TopicSink`: ``add`` and
    ``add_block``), or None to skip them.

    A file that ends early (no footer: a recording cut by a power loss) gives what its complete
    chunks hold; ``_Scan.cut`` says so.  A complete record that fails its CRC or decompression
    is an error, never a cut.
    """
    from mcap.records import Channel, Chunk, DataEnd, Footer, Message, Metadata, Schema
    from mcap.stream_reader import breakup_chunk, get_chunk_data_stream

    _StreamReader = _stream_reader()

    sc = _Scan()
    size = path.stat().st_size
    consumers: dict[int, object] = {}
    stats = sc.stats

    def message(cid, log_time, raw):
        st = stats.get(cid)
        if st is None:
            stats[cid] = [1, log_time, log_time]
        else:
            st[0] += 1
            st[2] = log_time
        c = consumers.get(cid)
        if c is not None:
            c.add(log_time, raw)

    def channel(ch):
        if ch.id not in sc.channels:
            sc.channels[ch.id] = ch
            consumers[ch.id] = on_channel(sc.schemas.get(ch.schema_id), ch) if on_channel else None

    def block(cid):
        def run(lt, blk):
            st = stats.get(cid)
            if st is None:
                stats[cid] = st = [0, int(lt[0]), 0]
            st[0] += len(lt)
            st[2] = int(lt[-1])
            c = consumers.get(cid)
            if c is not None:
                c.add_block(lt, blk)
        return run

    def chunk(rec):
        try:
            stream, n = get_chunk_data_stream(rec, validate_crc=True)
            data = stream.read(n) if n else b""
            walked = _walk_chunk(data)
            if walked is not None:
                for op, pos, length in walked[4]:
                    r = _chunk_record(data, op, pos, length)
                    if op == 3:
                        sc.schemas[r.id] = r
                    else:
                        channel(r)
                _deliver(data, walked, message, {c: block(c) for c in consumers
                                                 if consumers[c] is not None})
                return
            for r in breakup_chunk(rec, validate_crc=True):
                if isinstance(r, Schema):
                    sc.schemas[r.id] = r
                elif isinstance(r, Channel):
                    channel(r)
                elif isinstance(r, Message):
                    message(r.channel_id, r.log_time, r.data)
        except Exception as err:  # noqa: BLE001 - zstd/lz4 errors, CRCValidationError, struct
            raise _Damaged(f"{type(err).__name__}: {err}") from err

    with open(path, "rb") as f:
        reader = _StreamReader(f, emit_chunks=True, validate_crcs=True, record_size_limit=max(size, 1024))
        try:
            for rec in reader.records:
                if isinstance(rec, Chunk):
                    chunk(rec)
                    sc.chunks += 1
                elif isinstance(rec, Message):
                    message(rec.channel_id, rec.log_time, rec.data)
                elif isinstance(rec, Schema):
                    sc.schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channel(rec)
                elif isinstance(rec, Metadata):
                    if rec.name == META_RECORD and "meta" in rec.metadata:
                        sc.meta_json = rec.metadata["meta"]
                elif isinstance(rec, DataEnd):
                    sc.data_end = True
                elif isinstance(rec, Footer):
                    break
        except _Damaged:
            raise
        except Exception as err:  # noqa: BLE001 - EndOfFile, struct.error: a cut if at the end
            if f.tell() < size or sc.cut is not None:
                raise
            sc.cut = f"{type(err).__name__}: {err}" if str(err) else type(err).__name__
    return sc


def _cut_warning(path: Path, sc: _Scan) -> str | None:
    """The sentence a file cut short gets (None when every message was there)."""
    if sc.cut is None or sc.data_end:
        return None
    n = sum(v[0] for v in sc.stats.values())
    if not n:
        raise LogReadError(f"{path}: cut short (no summary or footer, as after a power loss) before the "
                           "end of its first chunk: no complete message to read")
    t0 = min(v[1] for v in sc.stats.values())
    t1 = max(v[2] for v in sc.stats.values())
    return (f"{path}: the file is cut short (no summary or footer, as after a power loss): read its "
            f"{sc.chunks} complete chunk(s), {n} messages up to {(t1 - t0) / 1e9:.3f} s after the first "
            f"(log time {t1 / 1e9:.3f} s); whatever was recorded after that is lost")


def _wrap(path: Path, err: Exception) -> LogReadError:
    return LogReadError(f"{path}: not a readable MCAP file: {type(err).__name__}: {err}")


def mcap_topics(path) -> list[TopicInfo]:
    """Topics, types, counts and per-topic time ranges, from one pass over the records (no
    message is decoded)."""
    path = Path(path)
    try:
        return scan_records(path).topics()
    except HydrologError:
        raise
    except Exception as err:  # noqa: BLE001 - any library failure on a bad file is a read error
        raise _wrap(path, err) from err


def _decoder_for(schema, channel, typestore_box: dict, issues: list[str]):
    """(decode raw -> message, typestore for the bulk path or None) of one channel: rosbags'
    deserializer for ros2msg / ros2idl schemas, ``json`` for JSON channels, else mcap_ros2."""
    enc = channel.message_encoding
    if enc == "json":
        return json.loads, None
    if enc == "cdr" and schema is not None and schema.encoding in ("ros2msg", "ros2idl"):
        from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

        try:
            if "store" not in typestore_box:
                typestore_box["store"] = get_typestore(Stores.EMPTY)
            ts = typestore_box["store"]
            text = schema.data.decode()
            types = get_types_from_msg(text, schema.name) if schema.encoding == "ros2msg" \
                else get_types_from_idl(text)
            ts.register({k: v for k, v in types.items() if k not in ts.fielddefs})
            if schema.name in ts.fielddefs:
                return (lambda raw, _t=schema.name: ts.deserialize_cdr(raw, _t)), ts
        except Exception:  # noqa: BLE001 - a schema rosbags cannot parse: mcap_ros2 below
            pass
    try:
        from mcap_ros2.decoder import DecoderFactory

        dec = DecoderFactory().decoder_for(enc, schema) if schema is not None else None
    except Exception:  # noqa: BLE001
        dec = None
    if dec is None:
        issues.append(f"{channel.topic}: encoding {enc} not decodable; skipped")
        return None, None
    return dec, None


def read_mcap_log(path, channel_map=None) -> Log:
    """Read a bare .mcap into the canonical Log (map: ros_default unless given), one pass:
    only the map's topics are decoded, straight into columns (:mod:`hydrolog.io.roscolumns`).
    A file cut short gives what its complete chunks hold, with a warning (docs/reading.md)."""
    path = Path(path)
    cmap = resolve_map(channel_map, "ros_default")
    want = set(cmap.topics()) | ({cmap.extra_topic} - {None})
    issues: list[str] = []
    box: dict = {}
    sinks: dict = {}

    def on_channel(schema, ch):
        if ch.topic in sinks or ch.topic == cmap.meta_topic or \
                ch.topic not in want | wanted_topics(cmap, [TopicInfo(ch.topic, "?", 0)]):
            return None
        decode, ts = _decoder_for(schema, ch, box, issues)
        if decode is None:
            return None
        typ = schema.name if schema is not None else ch.message_encoding
        sink = make_sinks(cmap, {ch.topic: typ}, lambda t: _safe(decode, path, t), typestore=ts)[ch.topic]
        sinks[ch.topic] = sink
        return sink

    try:
        sc = scan_records(path, on_channel)
        warning = _cut_warning(path, sc)
        if sc.cut is not None and warning is None:
            issues.append(f"the file ends inside its summary (index) section: every message was read")
        return log_from_sinks(sinks, sc.topics(), cmap, path=path, fmt="mcap", meta_json=sc.meta_json,
                              issues=issues, warnings=[warning] if warning else [])
    except HydrologError:
        raise
    except Exception as err:  # noqa: BLE001
        raise _wrap(path, err) from err


def _safe(decode, path: Path, topic: str):
    """A decoder whose failures are read errors naming the file and topic (never skipped)."""
    def run(raw):
        try:
            return decode(raw)
        except Exception as err:  # noqa: BLE001
            raise LogReadError(f"{path}: a {topic} message does not decode: "
                               f"{type(err).__name__}: {err}") from err
    return run


def write_mcap_log(log: Log, path, channel_map=None) -> None:
    """Write ``log`` as MCAP with ROS 2 messages per the default map (atomically)."""
    write_mcap_frames([log.frame], log.meta, path, channel_map)


def write_mcap_frames(frames, meta: LogMeta, path, channel_map=None) -> None:
    """:func:`write_mcap_log` of the log whose rows are ``frames`` (DataFrames with the same
    columns) one after the other, with ``meta``: the same bytes, one frame in memory at a time
    (the MCAP writer keeps one compressed chunk)."""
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
        for topic, typ, stamp, msg in messages_from_frames(frames, meta, cmap, ts):
            if topic not in channel_ids:
                if typ not in schema_ids:
                    text, _ = ts.generate_msgdef(typ, ros_version=2)
                    schema_ids[typ] = w.register_schema(typ, SchemaEncoding.ROS2, text.encode())
                channel_ids[topic] = w.register_channel(topic, MessageEncoding.CDR, schema_ids[typ])
            w.add_message(channel_ids[topic], log_time=stamp, data=bytes(ts.serialize_cdr(msg, typ)),
                          publish_time=stamp)
        w.add_metadata(META_RECORD, {"meta": meta_json(meta)})
        w.finish()
