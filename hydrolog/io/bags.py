"""ROS 1 bags, ROS 2 bag folders (sqlite3 and mcap storage) and bare .db3, through rosbags.

Reading uses ``rosbags.highlevel.AnyReader`` with a default typestore (ROS 2 Humble for ROS 2,
Noetic for ROS 1) for bags that carry no type definitions; the messages come through a bulk
path (a ROS 1 bag's chunks, a sqlite3 bag's rows, an MCAP storage file's chunk walk:
docs/reading.md) or, when the bag is not as that path expects, rosbags' own iteration.  Writing
uses the rosbags Writers with messages per the default map; the LogMeta goes in one
std_msgs/String message on ``/hydrolog/meta`` (the map's ``meta_topic``), which every ROS tool
can show.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hydrolog.errors import HydrologError, LogReadError, LogWriteError
from hydrolog.io.atomic import atomic_file, atomic_folder
from hydrolog.io.channelmap import resolve_map
from hydrolog.io.log import Log
from hydrolog.io.rosmsg import (STRING, TopicInfo, log_from_sinks, make_sinks, messages_from_log,
                                meta_json, wanted_topics)


def _kind(path: Path) -> str:
    return "bag" if path.suffix.lower() == ".bag" else ("db3" if path.is_file() else "ros2")


def _typestore(path: Path):
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS1_NOETIC if _kind(path) == "bag" else Stores.ROS2_HUMBLE)


def _reader(path: Path, light: bool = False):
    """rosbags' ``AnyReader``; ``light``: with rosbags' readers less what the bulk paths do not
    need (a ROS 1 bag's message index, a sqlite3 storage's count join), so without
    ``messages()`` for ROS 1."""
    from rosbags.highlevel import AnyReader

    from hydrolog.io.bag1chunks import chunk_reader
    from hydrolog.io.bag2rows import directory_reader

    reader = AnyReader([path], default_typestore=_typestore(path))
    if light and _kind(path) != "db3":
        reader.readers = [(chunk_reader if _kind(path) == "bag" else directory_reader)(path)]
    return reader


def _wrap(path: Path, err: Exception) -> LogReadError:
    what = {"bag": "ROS 1 bag", "ros2": "ROS 2 bag", "db3": "ROS 2 sqlite3 file"}[_kind(path)]
    hint = ""
    if _kind(path) == "bag" and "index" in str(err).lower():
        # rosbags reads indexed bags only; a bag whose recorder died (index_pos 0) or that was
        # cut short (index beyond the end) needs its index rebuilt first
        hint = ("; the bag was not closed or is cut short (its index is missing), and rosbags "
                "reads only indexed bags: `rosbag reindex` on a copy rebuilds the index from the "
                "chunks that are whole, then read the copy")
    return LogReadError(f"{path}: not a readable {what}: {type(err).__name__}: {err}{hint}")


SCAN_LIMIT = 64 * 2**20   # bytes: below this, listing scans the messages for per-topic times


def _size(path: Path) -> int:
    return sum(p.stat().st_size for p in path.iterdir()) if path.is_dir() else path.stat().st_size


def _topics(reader, path: Path | None = None) -> list[TopicInfo]:
    """Per-topic type and count; per-topic time ranges from a scan of the raw messages (no
    decoding) when the bag is small, else the bag's own range."""
    t0 = reader.start_time / 1e9 if reader.message_count else None
    t1 = reader.end_time / 1e9 if reader.message_count else None
    first: dict[str, int] = {}
    last: dict[str, int] = {}
    if path is not None and reader.message_count and _size(path) <= SCAN_LIMIT:
        for conn, stamp, _ in reader.messages():
            first.setdefault(conn.topic, stamp)
            last[conn.topic] = stamp
    out = []
    for name, info in sorted(reader.topics.items()):
        n = int(info.msgcount or 0)
        if name in first:
            out.append(TopicInfo(name, info.msgtype or "?", n, first[name] / 1e9, last[name] / 1e9))
        else:
            out.append(TopicInfo(name, info.msgtype or "?", n, t0 if n else None, t1 if n else None))
    return out


def bag_topics(path) -> list[TopicInfo]:
    """Topics, types and message counts of a bag (the time range is the bag's)."""
    from hydrolog.io.bag1chunks import NotBulk

    path = Path(path)
    try:
        try:
            with _reader(path, light=_size(path) > SCAN_LIMIT) as r:   # no scan: no index needed
                return _topics(r, path)
        except NotBulk:
            with _reader(path) as r:
                return _topics(r, path)
    except HydrologError:
        raise
    except Exception as err:  # noqa: BLE001 - any library failure on a bad file is a read error
        raise _wrap(path, err) from err


def read_bag_log(path, channel_map=None) -> Log:
    """Read a ROS 1 bag, ROS 2 bag folder or .db3 into the canonical Log: only the map's topics
    are read, straight into columns (:mod:`hydrolog.io.roscolumns`).  A ROS 1 bag is read chunk
    by chunk without rosbags' message index (:mod:`hydrolog.io.bag1chunks`), a ROS 2 sqlite3
    bag in batches of rows (:mod:`hydrolog.io.bag2rows`), a ROS 2 bag in MCAP storage by the
    bare-MCAP chunk walk (:mod:`hydrolog.io.bag2mcap`); a bag that is not as those expect goes
    through rosbags' own message iteration."""
    from hydrolog.io.bag1chunks import NotBulk

    path = Path(path)
    cmap = resolve_map(channel_map, "ros_default")
    try:
        return _read_bag(path, cmap, bulk=True)
    except NotBulk:
        pass
    except HydrologError:
        raise
    except Exception:  # noqa: BLE001 - anything unexpected: rosbags' own path decides below
        pass
    try:
        return _read_bag(path, cmap, bulk=False)
    except HydrologError:
        raise
    except Exception as err:  # noqa: BLE001
        raise _wrap(path, err) from err


def _read_bag(path: Path, cmap, bulk: bool) -> Log:
    """One read of ``path``: ``bulk`` through the chunk walk (raises NotBulk when the bag is
    not as it expects), else through rosbags' ``AnyReader.messages``."""
    from hydrolog.io.bag2mcap import feed_mcap_storage, mcap_storage

    with _reader(path, light=bulk) as r:
        topics = _topics(r)
        want = wanted_topics(cmap, topics)
        conns = [c for c in r.connections if c.topic in want]

        def decoder(topic):
            typ = types[topic]

            def run(raw):
                try:
                    return r.deserialize(raw, typ)
                except Exception as err:  # noqa: BLE001
                    raise _wrap(path, err) from err
            return run

        types = {c.topic: c.msgtype for c in conns if c.topic != cmap.meta_topic}
        sinks = make_sinks(cmap, types, decoder, typestore=r.typestore, ros1=not r.is2)
        meta = _MetaSink(lambda raw, typ: decoder_meta(r, raw, typ, path))
        by_id = {c.id: sinks.get(c.topic) or (meta.of(c.msgtype) if c.topic == cmap.meta_topic else None)
                 for c in conns}
        if bulk and r.is2 and mcap_storage(r.readers[0]):
            feed_mcap_storage(r.readers[0], conns, lambda c: by_id[c.id])
        elif bulk:
            for cid, times, block, items in _bulk_messages(r, conns):
                sink = by_id[cid]
                if sink is None:
                    continue
                if block is not None:
                    sink.add_block(times, block)
                    continue
                for t, raw in zip(times.tolist(), items):
                    sink.add(t, raw)
        else:
            for conn, stamp, raw in (r.messages(connections=conns) if conns else ()):
                sink = by_id[conn.id]
                if sink is not None:
                    sink.add(stamp, raw)
        for sink in sinks.values():
            sink.flush()
    return log_from_sinks(sinks, topics, cmap, path=path, fmt=_kind(path), meta_json=meta.json)


class _MetaSink:
    """The stored LogMeta's topic: the ``data`` of its last message (``add`` as a TopicSink's)."""

    def __init__(self, decode):
        self.decode, self.json, self.msgtype = decode, None, None

    def of(self, msgtype: str) -> "_MetaSink":
        self.msgtype = msgtype
        return self

    def add(self, stamp: int, raw) -> None:   # noqa: ARG002 - a sink's signature
        self.json = getattr(self.decode(bytes(raw), self.msgtype), "data", None)

    def add_block(self, stamps, block) -> None:
        for row in block:
            self.add(0, row.tobytes())


def _bulk_messages(r, conns):
    """``(connection id, times (N,) int64 ns, (N, L) uint8 block or None, N raw messages)`` from
    the bulk paths: a ROS 1 bag's chunks (:mod:`hydrolog.io.bag1chunks`), a ROS 2 sqlite3 bag's
    rows (:mod:`hydrolog.io.bag2rows`); each raises NotBulk when the bag is not as it expects.
    The block is there when every message of the group has one length."""
    from hydrolog.io.bag1chunks import NotBulk, chunk_messages
    from hydrolog.io.bag2rows import sqlite_batches

    if not conns:
        return
    if r.is2:
        for conn, times, data in sqlite_batches(r.readers[0], conns):
            lengths = np.fromiter(map(len, data), np.int64, len(data))
            block = np.frombuffer(b"".join(data), np.uint8).reshape(len(data), int(lengths[0])) \
                if (lengths == lengths[0]).all() else None
            yield conn.id, times, block, data
        return
    if len({c.topic for c in conns}) != len(conns):
        raise NotBulk("a topic on more than one connection")
    last: dict[int, int] = {}
    for cid, times, raw, start, length in chunk_messages(r.readers[0], {c.id for c in conns}):
        if times[0] < last.get(cid, times[0]) or (np.diff(times) < 0).any():
            raise NotBulk("times out of order on a connection")   # rosbags would sort them
        last[cid] = int(times[-1])
        block = None
        if (length == length[0]).all():
            L = int(length[0])
            block = np.lib.stride_tricks.sliding_window_view(np.frombuffer(raw, np.uint8), L)[start] \
                if L else np.zeros((len(start), 0), np.uint8)
        yield cid, times, block, (raw[s:s + L] for s, L in zip(start.tolist(), length.tolist()))


def decoder_meta(reader, raw, msgtype, path):
    try:
        return reader.deserialize(raw, msgtype)
    except Exception as err:  # noqa: BLE001
        raise _wrap(path, err) from err


def _write(log: Log, path: Path, make_writer, typestore, channel_map=None):
    cmap = resolve_map(channel_map, "ros_default")
    path = Path(path)
    if _kind(path) == "bag":  # a ROS 1 bag is one file
        staged = atomic_file(path)
    else:  # a ROS 2 bag is a folder; an existing one is replaced only by another
        staged = atomic_folder(path, replaceable=lambda p: (p / "metadata.yaml").is_file(), what="ROS 2 bag")
    try:
        with staged as tmp, make_writer(tmp) as w:
            conns = {}
            ns_first = None
            for topic, typ, stamp, msg in messages_from_log(log, cmap, typestore):
                if topic not in conns:
                    conns[topic] = w.add_connection(topic, typ, typestore=typestore)
                ns_first = stamp if ns_first is None else ns_first
                w.write(conns[topic], stamp, _serialize(typestore, msg, typ, path))
            if cmap.meta_topic:
                c = w.add_connection(cmap.meta_topic, STRING, typestore=typestore)
                meta = typestore.types[STRING](data=meta_json(log.meta))
                w.write(c, ns_first or 0, _serialize(typestore, meta, STRING, path))
    except HydrologError:
        raise
    except Exception as err:  # noqa: BLE001 - rosbags WriterError, OSError...
        raise LogWriteError(f"{path}: {type(err).__name__}: {err}") from err


def _serialize(typestore, msg, typ, path):
    if _kind(path) == "bag":
        return typestore.serialize_ros1(msg, typ)
    return typestore.serialize_cdr(msg, typ)


def write_ros1_bag(log: Log, path, channel_map=None) -> None:
    """ROS 1 bag (``.bag``) per the default map."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    _write(log, Path(path), Writer, get_typestore(Stores.ROS1_NOETIC), channel_map)


def _ros2(storage):
    from rosbags.rosbag2 import StoragePlugin, Writer

    plugin = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}[storage]
    return lambda p: Writer(p, version=9, storage_plugin=plugin)


def write_ros2_bag_mcap(log: Log, path, channel_map=None) -> None:
    """ROS 2 bag folder, MCAP storage (the ROS 2 default since Iron)."""
    from rosbags.typesys import Stores, get_typestore

    _write(log, Path(path), _ros2("mcap"), get_typestore(Stores.ROS2_HUMBLE), channel_map)


def write_ros2_bag_sqlite3(log: Log, path, channel_map=None) -> None:
    """ROS 2 bag folder, sqlite3 storage."""
    from rosbags.typesys import Stores, get_typestore

    _write(log, Path(path), _ros2("sqlite3"), get_typestore(Stores.ROS2_HUMBLE), channel_map)
