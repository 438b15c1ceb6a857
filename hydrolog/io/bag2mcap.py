"""ROS 2 bags in MCAP storage: each storage file streamed by the bare-MCAP path (a bulk fast path).

rosbags' MCAP storage reader yields one message at a time through a heap merge of every
chunk's message index.  Here rosbags opens the bag as always (metadata, connections, the
typestore from the bag's own definitions), and each storage file, in rosbags' order, is read
by the one-pass chunk walk of :mod:`hydrolog.io.mcaplog` (the mcap library's StreamReader,
CRCs checked), its wanted channels' messages handed to the caller's sinks.  Each topic's order
is rosbags' (log time order) exactly when its log times increase strictly in the file; that,
one channel per topic with the connection's type, CDR encoding and a whole file (footer read)
are checked, and :class:`~hydrolog.io.bag1chunks.NotBulk` is raised otherwise, so the caller
reads the bag with rosbags' own iteration (docs/reading.md).  A test compares both on every
ROS 2 MCAP-storage fixture.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hydrolog.io.bag1chunks import NotBulk


class _InOrder:
    """A sink's ``add`` / ``add_block``, refusing log times that do not increase strictly."""

    def __init__(self, sink):
        self.sink, self.last = sink, None

    def _check(self, first: int, times=None) -> None:
        if (self.last is not None and first <= self.last) or \
                (times is not None and len(times) > 1 and (np.diff(times) <= 0).any()):
            raise NotBulk("a topic's log times do not increase in the file")

    def add(self, stamp: int, raw) -> None:
        self._check(stamp)
        self.last = stamp
        self.sink.add(stamp, raw)

    def add_block(self, stamps: np.ndarray, block: np.ndarray) -> None:
        if not len(stamps):
            return
        self._check(int(stamps[0]), stamps)
        self.last = int(stamps[-1])
        self.sink.add_block(stamps, block)


def mcap_storage(reader2) -> bool:
    """Whether a rosbags rosbag2 Reader's bag folder keeps its messages in MCAP storage."""
    from rosbags.rosbag2.reader import DirectoryReader
    from rosbags.rosbag2.storage_mcap import McapReader

    storage = getattr(reader2, "storage", None)
    return isinstance(storage, DirectoryReader) and any(isinstance(s, McapReader) for s in storage.storages)


def mcap_storages(reader2) -> list:
    """The MCAP storages (rosbags' readers) of a ROS 2 bag folder, in rosbags' order (NotBulk
    if it is not an uncompressed bag in MCAP storage)."""
    from rosbags.rosbag2.reader import DirectoryReader
    from rosbags.rosbag2.storage_mcap import McapReader

    storage = reader2.storage
    if not isinstance(storage, DirectoryReader) or storage.metadata.compression_mode or \
            not storage.storages or not all(isinstance(s, McapReader) for s in storage.storages):
        raise NotBulk("not an uncompressed bag in MCAP storage")
    return list(storage.storages)


def feed_mcap_storage(reader2, conns, consumer) -> None:
    """Hand the messages of ``conns`` (the reader's connections, one per topic) to
    ``consumer(connection)`` (an object with ``add(stamp, raw)`` and ``add_block(stamps,
    block)``, or None to skip), each storage file in turn."""
    from hydrolog.io.bag2rows import connection_map
    from hydrolog.io.mcaplog import scan_records

    if len({c.topic for c in conns}) != len(conns):
        raise NotBulk("a topic on more than one connection")
    for storage in mcap_storages(reader2):
        path = Path(storage.path)
        connmap = connection_map(storage, conns)       # rosbags' storage connection id: channel id

        def on_channel(schema, ch):
            conn = connmap.get(ch.id)
            if conn is None:
                return None
            if ch.topic != conn.topic or ch.message_encoding != "cdr" or schema is None \
                    or schema.name != conn.msgtype:
                raise NotBulk("a channel that is not the connection's")
            target = consumer(conn)
            return _InOrder(target) if target is not None else None

        try:
            sc = scan_records(path, on_channel)
        except Exception as err:  # noqa: BLE001 - the walk wraps what it meets in a chunk
            cause = err
            while cause is not None and not isinstance(cause, NotBulk):
                cause = cause.__cause__ or cause.__context__
            if cause is not None:
                raise NotBulk(str(cause)) from err
            raise
        if sc.cut is not None or not sc.data_end:
            raise NotBulk("the storage file is not whole")
