"""The ROS 1 chunk walk (hydrolog.io.bag1chunks) against rosbags' Reader, on every ROS 1 bag.

- every connection's messages, times and bytes, as rosbags' ``Reader.messages`` gives them:
  the recorded fixture, hydrolog's and rosbags' writers, bz2 and lz4 chunks, many small chunks;
- the whole read equals the read through rosbags' own iteration, and the bags the walk does not
  take (a topic on two connections, times out of order) still read the same, through rosbags;
- a bag that is not indexed or is cut short fails as rosbags makes it fail.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hydrolog.errors import LogReadError
from hydrolog.io import read_log, write_log
from hydrolog.io.bag1chunks import NotBulk, chunk_messages, chunk_reader
from hydrolog.io.bags import _read_bag
from hydrolog.io.channelmap import resolve_map

from .conftest import make_log
from .test_roscolumns import FIXTURES, _varied_bags


def _rewrite(src: Path, dst: Path, *, compression=None, chunk=None, twice=None, swap=None) -> Path:
    """``src`` written again by rosbags' Writer: ``compression`` ('bz2', 'lz4'), ``chunk`` bytes
    per chunk, topic ``twice`` on a second connection (every other message), messages ``swap``
    of that topic (every 7th pair) written in reverse time order."""
    from rosbags.rosbag1 import Reader, Writer

    w = Writer(dst)
    if compression:
        w.set_compression(getattr(Writer.CompressionFormat, compression.upper()))
    if chunk:
        w.chunk_threshold = chunk
    with Reader(src) as r, w:
        conns, second = {}, {}
        for c in r.connections:
            conns[c.id] = w.add_connection(c.topic, c.msgtype, msgdef=c.msgdef.data, md5sum=c.digest)
            if c.topic == twice:
                second[c.id] = w.add_connection(c.topic, c.msgtype, msgdef=c.msgdef.data, md5sum=c.digest,
                                                callerid="/other")
        held = None
        for k, (c, t, raw) in enumerate(r.messages()):
            if c.topic == swap and held is None and k % 7 == 0:
                held = (c, t, raw)
                continue
            out = second[c.id] if c.id in second and k % 2 else conns[c.id]
            w.write(out, t, raw)
            if held is not None and c.topic == swap:
                w.write(conns[held[0].id], held[1], held[2])
                held = None
    return dst


def _cpp_layout(src: Path, dst: Path) -> Path:
    """``src`` written as ROS 1's own recorder lays chunks out: a connection record before each
    connection's first message in every chunk, the index entry pointing at that record."""
    from rosbags.rosbag1 import Reader, Writer
    from rosbags.rosbag1.writer import Header, RecordType, serialize_uint32

    class CppWriter(Writer):
        def write(self, connection, timestamp, data):
            chunk = self.chunks[-1]
            first = connection.id not in chunk.connections
            chunk.connections[connection.id].append((timestamp, chunk.data.tell()))
            if first:
                self.write_connection(connection, chunk.data)
            chunk.start, chunk.end = min(timestamp, chunk.start), max(timestamp, chunk.end)
            header = Header()                  # fields in name order, as rosbag's std::map has them
            header.set_uint32("conn", connection.id)
            header["op"] = bytes([RecordType.MSGDATA])
            header.set_time("time", timestamp)
            header.write(chunk.data)
            chunk.data.write(serialize_uint32(len(data)) + bytes(data))
            if chunk.data.tell() > self.chunk_threshold:
                self.write_chunk(chunk)

    w = CppWriter(dst)
    w.chunk_threshold = 4000
    with Reader(src) as r, w:
        conns = {c.id: w.add_connection(c.topic, c.msgtype, msgdef=c.msgdef.data, md5sum=c.digest)
                 for c in r.connections}
        for c, t, raw in r.messages():
            w.write(conns[c.id], t, raw)
    return dst


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    d = tmp_path_factory.mktemp("bag1")
    write_log(make_log(n=400), d / "h.bag")
    out = {"hydrolog": d / "h.bag", "varied": _varied_bags(d)[0]}
    out["bz2"] = _rewrite(d / "h.bag", d / "bz2.bag", compression="bz2", chunk=3000)
    out["lz4"] = _rewrite(d / "h.bag", d / "lz4.bag", compression="lz4", chunk=3000)
    out["small chunks"] = _rewrite(out["varied"], d / "small.bag", chunk=700)
    out["two connections"] = _rewrite(d / "h.bag", d / "two.bag", twice="/joint_states")
    out["rosbag layout"] = _cpp_layout(d / "h.bag", d / "cpp.bag")
    out["out of order"] = _rewrite(d / "h.bag", d / "swap.bag", swap="/joint_states", chunk=5000)
    if (FIXTURES / "evo" / "tf_example.bag").is_file():
        out["evo"] = FIXTURES / "evo" / "tf_example.bag"
    return out


def _library(path: Path) -> dict[int, list]:
    from rosbags.rosbag1 import Reader

    with Reader(path) as r:
        return {c.id: [(t, bytes(raw)) for _, t, raw in r.messages(connections=[c])] for c in r.connections}


def _walked(path: Path) -> dict[int, list]:
    out: dict[int, list] = {}
    with chunk_reader(path) as r:
        for cid, times, raw, start, length in chunk_messages(r, {c.id for c in r.connections}):
            out.setdefault(cid, []).extend(
                (t, raw[s:s + n]) for t, s, n in zip(times.tolist(), start.tolist(), length.tolist()))
    return out


def test_chunk_walk_gives_rosbags_messages_on_every_ros1_bag(bags):
    seen = 0
    for name, path in bags.items():
        lib, ours = _library(path), _walked(path)
        assert set(ours) <= set(lib), name
        for cid, msgs in lib.items():
            walk = sorted(ours.get(cid, []), key=lambda m: m[0])     # rosbags sorts by time, stably
            assert walk == msgs, f"{name}: connection {cid}"
            seen += len(msgs)
    assert seen > 5000


def test_chunk_reader_lists_what_rosbags_lists(bags):
    from rosbags.rosbag1 import Reader

    for name, path in bags.items():
        with Reader(path) as lib, chunk_reader(path) as ours:
            assert ours.topics.keys() == lib.topics.keys(), name
            for k, info in lib.topics.items():
                assert (ours.topics[k].msgtype, ours.topics[k].msgcount) == (info.msgtype, info.msgcount), name
            assert [c[:5] + c[6:7] for c in ours.connections] == [c[:5] + c[6:7] for c in lib.connections]
            assert [c.msgcount for c in ours.connections] == [c.msgcount for c in lib.connections], name
            assert (ours.start_time, ours.end_time) == (lib.start_time, lib.end_time)


def _same(a, b):
    assert list(a.frame.columns) == list(b.frame.columns)
    for c in a.frame.columns:
        np.testing.assert_array_equal(a.frame[c].to_numpy(), b.frame[c].to_numpy(), err_msg=c)
    assert a.meta.to_dict() == b.meta.to_dict()


def check_read(path: Path, refused: bool):
    """``read_log`` gives what rosbags' own iteration gives; the bulk path gives it too, or
    (``refused``) steps aside with NotBulk.  Returns the Log."""
    cmap = resolve_map(None, "ros_default")
    slow = _read_bag(path, cmap, bulk=False)
    _same(read_log(path), slow)
    if refused:
        with pytest.raises(NotBulk):
            _read_bag(path, cmap, bulk=True)
    else:
        _same(_read_bag(path, cmap, bulk=True), slow)
        assert np.isfinite(slow.frame["q1"].to_numpy()).sum() > 100
    return slow


@pytest.mark.parametrize("name", ["hydrolog", "varied", "bz2", "lz4", "small chunks", "rosbag layout",
                                  "two connections", "out of order"])
def test_read_equals_rosbags_iteration_and_falls_back(bags, name):
    check_read(bags[name], refused=name in ("two connections", "out of order"))


def _unindexed(src: Path, dst: Path) -> Path:
    data = bytearray(src.read_bytes())
    at = data.index(b"index_pos=") + len(b"index_pos=")
    data[at:at + 8] = bytes(8)              # as a recorder that died leaves it
    dst.write_bytes(bytes(data))
    return dst


def test_unindexed_or_cut_bags_fail_as_rosbags_fails(bags, tmp_path):
    from rosbags.rosbag1 import Reader, ReaderError

    src = bags["lz4"]
    cut = tmp_path / "cut.bag"
    cut.write_bytes(src.read_bytes()[: src.stat().st_size * 2 // 3])
    for p in (_unindexed(src, tmp_path / "noindex.bag"), cut):
        with pytest.raises(ReaderError) as lib:
            Reader(p).open()
        with pytest.raises(ReaderError) as ours:
            chunk_reader(p).open()
        assert str(ours.value) == str(lib.value)
        with pytest.raises(LogReadError, match="rosbag reindex"):
            read_log(p)


def test_an_index_rosbags_refuses_is_refused_through_rosbags(bags, tmp_path):
    data = bytearray(bags["hydrolog"].read_bytes())
    at = data.index(b"ver=", data.index(b"op=\x04"))        # the first index data record's version
    data[at + 4] = 2
    p = tmp_path / "ver2.bag"
    p.write_bytes(bytes(data))
    with pytest.raises(NotBulk):
        chunk_reader(p).open()
    with pytest.raises(LogReadError, match="IDXDATA version 2"):
        read_log(p)
