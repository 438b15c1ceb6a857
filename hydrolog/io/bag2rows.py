"""ROS 2 sqlite3 bags: the wanted topics' rows fetched in batches (a bulk fast path).

rosbags' ``AnyReader.messages`` on a sqlite3 bag runs one query ordered by timestamp and
yields one ``(connection, timestamp, data)`` tuple per row through three generators and a
heap merge.  :func:`sqlite_batches` selects the same messages (those of the wanted topics, each
storage file in turn as rosbags reads them) on rosbags' own open database connection, in the
order they are stored (one sequential scan instead of a walk of the timestamp index), and hands
them over in batches, per topic, without a Python object per message beyond the row the
database gives.

Each topic's order is rosbags' (timestamp order) when its timestamps increase strictly in the
order stored (equal timestamps come out in the query plan's order): :func:`sqlite_batches`
checks it and raises
:class:`~hydrolog.io.bag1chunks.NotBulk` otherwise, as it does for compressed bags, non-sqlite3
storage and anything else it does not expect; the caller then reads the bag with rosbags'
own iteration (docs/reading.md).  A test compares both on every ROS 2 fixture.
"""

from __future__ import annotations

from itertools import islice
from operator import itemgetter
from typing import Iterator

import numpy as np

from hydrolog.io.bag1chunks import NotBulk

BATCH_ROWS = 65536   # rows fetched from the database at a time
_FIRST, _SECOND, _THIRD = itemgetter(0), itemgetter(1), itemgetter(2)


def directory_reader(path):
    """rosbags' rosbag2 ``Reader`` for a bag folder, its sqlite3 storages opened without the
    per-topic message count.

    rosbags' ``Sqlite3Reader`` counts each topic's messages with a join over every message
    (SQLite builds an index of the whole table for it: seconds on an hour of messages); the
    folder's reader never uses those counts (its own come from ``metadata.yaml``).  The storage
    here reads the topics and message definitions with rosbags' queries minus the count, for
    the current schema (4 and later); older schemas go through rosbags' own ``_open``.  A test
    checks the connections equal rosbags' on every fixture.
    """
    from rosbags.interfaces import Connection, ConnectionExtRosbag2, MessageDefinition, MessageDefinitionFormat
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.metadata import parse_qos
    from rosbags.rosbag2.reader import DirectoryReader
    from rosbags.rosbag2.storage_sqlite3 import Sqlite3Reader

    fmtmap = {"ros2msg": MessageDefinitionFormat.MSG, "ros2idl": MessageDefinitionFormat.IDL}

    class Storage(Sqlite3Reader):
        def _open(self):
            cur = self.dbconn.cursor()
            tables = cur.execute('SELECT count(*) FROM sqlite_master WHERE type="table" '
                                 'AND name IN ("messages", "topics")').fetchone()
            schema = -1
            if tables and tables[0] == 2 and cur.execute("PRAGMA table_info(schema)").fetchall():
                schema = (cur.execute("SELECT schema_version FROM schema").fetchone() or (-1,))[0]
            if schema < 4:
                return super()._open()
            msgtypes = [{"name": x[0], "encoding": x[1], "msgdef": x[2], "digest": x[3]}
                        for x in cur.execute("SELECT topic_type, encoding, encoded_message_definition,"
                                             " type_description_hash FROM message_definitions ORDER BY id")]

            def msgdef(name):
                if (m := next((x for x in msgtypes if x["name"] == name), None)):
                    return MessageDefinition(fmtmap[m["encoding"]], m["msgdef"])
                return MessageDefinition(MessageDefinitionFormat.NONE, "")

            self.schema, self.msgtypes = schema, msgtypes
            self.connections = [
                Connection(cid, topic, typ, msgdef(typ), digest, 0,
                           ConnectionExtRosbag2(fmt, parse_qos(qos)), self)
                for cid, topic, typ, fmt, qos, digest in cur.execute(
                    "SELECT id, name, type, serialization_format, offered_qos_profiles, "
                    "type_description_hash FROM topics ORDER BY id")]
            return None

    class Directory(DirectoryReader):
        STORAGE_PLUGINS = {**DirectoryReader.STORAGE_PLUGINS, "sqlite3": Storage}

    reader = Reader(path)
    if isinstance(reader.storage, DirectoryReader):
        reader.storage = Directory(reader.path)
    return reader


def connection_map(storage, conns) -> dict[int, object]:
    """Storage connection id -> the reader's connection, matched as rosbags'
    ``DirectoryReader.messages`` matches them (topic, type, QoS and hash)."""
    out = {}
    for x in storage.connections:
        y = next((y for y in conns if y.topic == x.topic and y.msgtype == x.msgtype and y.ext == x.ext
                  and (not x.digest or not y.digest or y.digest == x.digest)), None)
        if y is not None:
            out[x.id] = y
    return out


def _storages(reader2, conns) -> list[tuple[object, dict[int, object]]]:
    """(sqlite3 storage, storage connection id -> the reader's connection) per storage file."""
    from rosbags.rosbag2.reader import DirectoryReader
    from rosbags.rosbag2.storage_sqlite3 import Sqlite3Reader

    storage = reader2.storage
    if isinstance(storage, Sqlite3Reader):
        ids = {c.id for c in conns}
        return [(storage, {c.id: c for c in storage.connections if c.id in ids})]
    if not isinstance(storage, DirectoryReader) or storage.metadata.compression_mode:
        raise NotBulk("not an uncompressed sqlite3 bag")
    if not all(isinstance(st, Sqlite3Reader) for st in storage.storages):
        raise NotBulk("not a sqlite3 storage")
    return [(st, connection_map(st, conns)) for st in storage.storages]


def sqlite_batches(reader2, conns) -> Iterator[tuple[object, np.ndarray, list]]:
    """The messages of ``conns`` (the reader's connections) in batches: ``(connection,
    timestamps (N,) int64 ns, data (N,) bytes)``, per topic in rosbags' order."""
    if len({c.topic for c in conns}) != len(conns):
        raise NotBulk("a topic on more than one connection")
    for storage, connmap in _storages(reader2, conns):
        if not connmap or storage.dbconn is None:
            continue
        ids = sorted(connmap)
        # rowid order (one sequential scan): each topic's order is rosbags' (timestamp order)
        # when its timestamps increase, which is checked below
        cur = storage.dbconn.execute(
            "SELECT topic_id, timestamp, data FROM messages WHERE topic_id IN "
            f"({','.join('?' for _ in ids)})", ids)
        last: dict[int, int] = {}
        while True:
            rows = list(islice(cur, BATCH_ROWS))
            if not rows:
                break
            n = len(rows)
            cid = np.fromiter(map(_FIRST, rows), np.int64, n)
            stamp = np.fromiter(map(_SECOND, rows), np.int64, n)
            data = list(map(_THIRD, rows))
            del rows
            for c in np.unique(cid).tolist():
                sel = np.flatnonzero(cid == c)
                t = stamp[sel]
                if (len(t) > 1 and (np.diff(t) <= 0).any()) or t[0] <= last.get(c, t[0] - 1):
                    raise NotBulk("a topic's timestamps do not increase in the order stored")
                last[c] = int(t[-1])
                picked = data if len(sel) == len(data) else \
                    (list(itemgetter(*sel.tolist())(data)) if len(sel) > 1 else [data[sel[0]]])
                yield connmap[c], t, picked
