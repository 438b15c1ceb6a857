"""ROS 1 bags read chunk by chunk, without rosbags' whole-bag index (a bulk fast path).

rosbags' ``rosbag1.Reader.open`` turns every index entry of the bag into a Python object
before the first message is read (hundreds of MB on an hour of messages).  :class:`ChunkReader`
is rosbags' own Reader with that one step left out: the bag header, the connection and
chunk-info records and every chunk's record header are read by rosbags as usual (so
``AnyReader`` builds its typestore from the bag's message definitions exactly as it does
otherwise); the index data records are only stepped over.

:func:`chunk_messages` then reads, in the order of the chunk infos, each chunk that holds a
wanted connection: its data decompressed by rosbags' decompressor, the index data records
after it (headers parsed by rosbags' ``Header``) give each connection's ``(time, offset)``
entries as numpy columns, and the message data record at each offset is located with numpy
against a *template* header (the first entry's, parsed by rosbags and checked field by field):
a record whose header has the template's length and every byte of it but the ``conn`` and
``time`` values equal is read at the template's offsets; any other record is read the way
rosbags' ``Reader.messages`` reads it (connection records stepped over, one header at a time).
Whatever is not as expected -- another index version, a record that is not message data, a
header ``conn`` or ``time`` other than the index's, a topic on more than one connection, times
out of order on a connection (rosbags would reorder them) -- raises :class:`NotBulk`, and the
caller reads the bag with rosbags' own Reader instead (docs/reading.md).  A test compares both
on every ROS 1 fixture, compressed (bz2, lz4) and damaged bags included.
"""

from __future__ import annotations

import os
from collections import defaultdict
from io import BytesIO
from typing import Iterator

import numpy as np

#: one index data entry (rosbag format 2.0): time sec, time nsec, offset in the chunk
INDEX_ENTRY = np.dtype([("sec", "<u4"), ("nsec", "<u4"), ("offset", "<u4")])


class NotBulk(Exception):
    """The bag is not as the chunk walk expects: read it with rosbags' Reader instead."""


def chunk_reader(path):
    """A :class:`rosbags.rosbag1.Reader` for ``path`` that does not build the message index."""
    from rosbags.rosbag1.reader import Header, Reader, RecordType, read_uint32

    class ChunkReader(Reader):
        """rosbags' Reader; ``open`` steps over the index data records instead of keeping an
        object per message (``messages`` is then not available: use :func:`chunk_messages`)."""

        def read_index_data(self, pos, indexes):   # noqa: ARG002 - rosbags' signature
            # rosbags reads the 47-byte header of version 1 only (an error otherwise): the
            # walk steps aside for anything else; the connections indexed per chunk are kept
            # (rosbags takes a chunk's messages from these records, not from its chunk info)
            if read_uint32(self.bio) != 47:
                raise NotBulk("index data header of another length")
            self.bio.seek(-4, os.SEEK_CUR)
            header = Header.read(self.bio, RecordType.IDXDATA)
            if header.get_uint32("ver") != 1:
                raise NotBulk("index data version")
            self.indexed.setdefault(pos, set()).add(header.get_uint32("conn"))
            self.bio.seek(read_uint32(self.bio), os.SEEK_CUR)

        def open(self):
            self.indexed: dict[int, set[int]] = {}
            super().open()
            counts: dict[int, int] = defaultdict(int)
            for info in self.chunk_infos:
                for conn, n in info.connection_counts.items():
                    counts[conn] += n
            self.connections = [c._replace(msgcount=counts[c.id]) for c in self.connections]

        def messages(self, *args, **kwargs):
            raise NotBulk("the chunk reader keeps no message index")

    return ChunkReader(path)


def _header_fields(raw: bytes, pos: int) -> dict[str, tuple[int, int]] | None:
    """name -> (value offset, value length) of the record header at ``pos`` (None if it does
    not parse as ``len name=value`` fields)."""
    if pos + 4 > len(raw):
        return None
    size = int.from_bytes(raw[pos:pos + 4], "little")
    end = pos + 4 + size
    if end > len(raw):
        return None
    out = {}
    p = pos + 4
    while p < end:
        if p + 4 > end:
            return None
        n = int.from_bytes(raw[p:p + 4], "little")
        p += 4
        field = raw[p:p + n]
        eq = field.find(b"=")
        if p + n > end or eq < 0:
            return None
        out[field[:eq].decode("latin-1")] = (p + eq + 1, n - eq - 1)
        p += n
    return out


class _Template:
    """A message data record header: its length and every byte but the conn and time values
    (and the data length after it)."""

    def __init__(self, raw: bytes, pos: int):
        from rosbags.rosbag1.reader import Header, RecordType

        fields = _header_fields(raw, pos)
        if fields is None or set(fields) - {"op", "conn", "time"} or fields.get("op", (0, 0))[1] != 1 \
                or fields.get("conn", (0, 0))[1] != 4 or fields.get("time", (0, 0))[1] != 8:
            raise NotBulk("message data header with other fields")
        lib = Header.read(BytesIO(raw[pos:]), RecordType.MSGDATA)   # rosbags' own reading
        if {k: raw[o:o + n] for k, (o, n) in fields.items()} != dict(lib):
            raise NotBulk("message data header read differently")
        self.size = int.from_bytes(raw[pos:pos + 4], "little")
        self.width = 4 + self.size + 4         # header length, header, data length
        self.conn = fields["conn"][0] - pos
        self.time = fields["time"][0] - pos
        mask = np.ones(self.width, bool)
        mask[self.conn:self.conn + 4] = False
        mask[self.time:self.time + 8] = False
        mask[-4:] = False                      # the data length is the message's own
        self.skel_idx = np.flatnonzero(mask)
        self.skel_val = np.frombuffer(raw, np.uint8, self.width, pos)[self.skel_idx].copy()


def _one_record(raw: bytes, pos: int) -> tuple[int, int, int, int, int]:
    """(data start, data length, header conn, header time ns, header position) of the message
    at ``pos``, read as rosbags' ``Reader.messages`` reads it (connection records before it
    stepped over)."""
    from rosbags.rosbag1.reader import Header, RecordType, read_bytes, read_uint32

    chunk = BytesIO(raw)
    chunk.seek(pos)
    while True:
        at = chunk.tell()
        header = Header.read(chunk)
        op = header.get_uint8("op")
        if op != RecordType.CONNECTION:
            break
        chunk.seek(read_uint32(chunk), os.SEEK_CUR)
    if op != RecordType.MSGDATA:
        raise NotBulk("an index entry does not lead to message data")
    length = read_uint32(chunk)
    start = chunk.tell()
    read_bytes(chunk, length)
    return start, length, header.get_uint32("conn"), header.get_time("time"), at


def _locate(raw: bytes, offsets: np.ndarray, conn: int, times: np.ndarray,
            tpl: list) -> tuple[np.ndarray, np.ndarray]:
    """(data start (N,), data length (N,)) of the messages at index ``offsets`` of one chunk."""
    n = len(raw)
    a = np.frombuffer(raw, np.uint8)
    if not tpl:
        tpl.append(_Template(raw, _one_record(raw, int(offsets[0]))[4]))
    t = tpl[0]
    start = offsets + t.width
    length = np.zeros(len(offsets), np.int64)
    fits = offsets + t.width <= n
    ok = np.zeros(len(offsets), bool)
    if fits.any():
        rows = np.lib.stride_tricks.sliding_window_view(a, t.width)[offsets[fits]]
        good = (rows[:, t.skel_idx] == t.skel_val).all(axis=1)
        rows = rows[good]
        at = np.flatnonzero(fits)[good]
        hconn = rows[:, t.conn:t.conn + 4].copy().view("<u4")[:, 0]
        htime = rows[:, t.time:t.time + 4].copy().view("<u4")[:, 0].astype(np.int64) * 1_000_000_000 \
            + rows[:, t.time + 4:t.time + 8].copy().view("<u4")[:, 0]
        if (hconn != conn).any() or (htime != times[at]).any():
            raise NotBulk("a message header names another connection or time than the index")
        length[at] = rows[:, -4:].copy().view("<u4")[:, 0]
        ok[at] = True
    for k in np.flatnonzero(~ok):
        s, L, c, tm, _ = _one_record(raw, int(offsets[k]))
        if c != conn or tm != times[k]:
            raise NotBulk("a message header names another connection or time than the index")
        start[k], length[k] = s, L
    if len(start) and (start + length > n).any():
        raise NotBulk("a message runs past the end of its chunk")
    return start, length


def chunk_messages(reader, wanted: set[int]) -> Iterator[tuple[int, np.ndarray, bytes, np.ndarray, np.ndarray]]:
    """The messages of the ``wanted`` connection ids, chunk by chunk in the order of the chunk
    infos: ``(conn id, times (N,) int64 ns, chunk data, data starts (N,), data lengths (N,))``
    per connection and chunk, in index order (the order rosbags gives them, which the caller
    must check is time order).  Holds one chunk at a time."""
    from rosbags.rosbag1.reader import Header, RecordType, read_bytes, read_uint32

    bio = reader.bio
    tpl: list = []
    for info in reader.chunk_infos:
        if not wanted & reader.indexed.get(info.pos, set()):
            continue
        chunk = reader.chunks[info.pos]
        bio.seek(chunk.datapos)
        raw = chunk.decompressor(read_bytes(bio, chunk.datasize))
        entries: dict[int, list] = {}
        for _ in range(len(info.connection_counts)):
            header = Header.read(bio, RecordType.IDXDATA)
            if header.get_uint32("ver") != 1:
                raise NotBulk("index data version")
            conn, count = header.get_uint32("conn"), header.get_uint32("count")
            size = read_uint32(bio)
            if size != count * INDEX_ENTRY.itemsize:
                raise NotBulk("index data size")
            buf = read_bytes(bio, size)
            if conn in wanted:
                entries.setdefault(conn, []).append(np.frombuffer(buf, INDEX_ENTRY))
        for conn, parts in entries.items():
            idx = np.concatenate(parts) if len(parts) > 1 else parts[0]
            if not len(idx):
                continue
            times = idx["sec"].astype(np.int64) * 1_000_000_000 + idx["nsec"]
            start, length = _locate(raw, idx["offset"].astype(np.int64), conn, times, tpl)
            yield conn, times, raw, start, length
