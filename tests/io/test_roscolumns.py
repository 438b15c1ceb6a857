"""The bulk paths of the ROS read path against the libraries, on every topic of every fixture.

- fixed-layout messages cut by byte offsets (hydrolog.io.roscolumns) give what rosbags'
  deserializer gives, field by field; a message whose layout differs goes per message;
- the walk over a decompressed MCAP chunk (hydrolog.io.mcaplog) gives the records the mcap
  library's own ``breakup_chunk`` gives.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hydrolog.io import read_log, write_log
from hydrolog.io.roscolumns import TopicSink, field_value, find_layout, header_stamp_ns

from .conftest import make_log

FIXTURES = Path(__file__).resolve().parents[3] / "shared" / "fixtures"
SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"


def _leaf(msg, path):
    cur = msg
    for p in path:
        cur = cur[p] if isinstance(p, int) else getattr(cur, p)
    return np.asarray(cur).reshape(-1)


def _bag_messages(path: Path):
    """topic -> (msgtype, typestore, ros1, [(record ns, raw)]) through rosbags."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    ros1 = path.suffix == ".bag"
    out = {}
    with AnyReader([path], default_typestore=get_typestore(
            Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)) as r:
        for conn, stamp, raw in r.messages():
            out.setdefault(conn.topic, (conn.msgtype, r.typestore, ros1, []))[3].append((stamp, bytes(raw)))
    return out


def _files(tmp_path_factory):
    """Every fixture with messages, plus bags written here by rosbags' writers and hydrolog's."""
    files = []
    if FIXTURES.is_dir():
        files += [FIXTURES / "evo" / "tf_example.bag", FIXTURES / "ros2-rosbag2" / "talker_mcap",
                  FIXTURES / "ros2-rosbag2" / "talker_sqlite3", FIXTURES / "ros2-rosbag2" / "cdr_test_mcap"]
    d = tmp_path_factory.mktemp("bulk")
    log = make_log(n=150)
    for name, fmt in (("h.bag", None), ("h_ros2", None), ("h_sqlite", "ros2-sqlite3")):
        write_log(log, d / name, format=fmt)
        files.append(d / name)
    files += _varied_bags(d)
    return files


def _varied_bags(d: Path):
    """JointState as drivers publish it: velocity and effort filled, frame_id changing length
    now and then, joint order flipping: layouts that differ from message to message."""
    from rosbags.rosbag1 import Writer as W1
    from rosbags.rosbag2 import Writer as W2
    from rosbags.typesys import Stores, get_typestore

    out = []
    for ros1 in (True, False):
        ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
        T = ts.types
        rng = np.random.default_rng(3)
        path = d / ("varied.bag" if ros1 else "varied_ros2")
        w = W1(path) if ros1 else W2(path, version=9)
        with w:
            c = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=ts)
            cp = w.add_connection("/hydraulics/j1/pressure_a", "sensor_msgs/msg/FluidPressure", typestore=ts)
            for k in range(300):
                st = 1_700_000_000_000_000_000 + k * 25_000_000
                hk = {"seq": k} if ros1 else {}
                frame = "arm" if k % 37 else "base_link_long_name"
                hdr = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
                    sec=st // 10**9, nanosec=st % 10**9), frame_id=frame, **hk)
                names = ["j1", "j2", "j3", "j4"] if k % 50 else ["j4", "j3", "j2", "j1"]
                msg = T["sensor_msgs/msg/JointState"](header=hdr, name=names, position=rng.normal(size=4),
                                                      velocity=rng.normal(size=4),
                                                      effort=rng.normal(size=4 if k % 61 else 2))
                ser = ts.serialize_ros1 if ros1 else ts.serialize_cdr
                w.write(c, st, ser(msg, msg.__msgtype__))
                fp = T["sensor_msgs/msg/FluidPressure"](header=hdr, fluid_pressure=float(rng.normal(5e6, 1e5)),
                                                        variance=float(k))
                w.write(cp, st + 1000, ser(fp, fp.__msgtype__))
        out.append(path)
    return out


@pytest.fixture(scope="module")
def bag_files(tmp_path_factory):
    return _files(tmp_path_factory)


def test_layout_offsets_give_rosbags_values_on_every_topic(bag_files):
    checked = 0
    for path in bag_files:
        for topic, (typ, ts, ros1, msgs) in _bag_messages(path).items():
            de = ts.deserialize_ros1 if ros1 else ts.deserialize_cdr
            layouts = {}
            for _, raw in msgs:
                if len(raw) not in layouts:
                    layouts[len(raw)] = find_layout(raw, typ, ts, ros1)
                lay = layouts[len(raw)]
                if lay is None:
                    continue
                buf = np.frombuffer(raw, np.uint8)
                if not np.array_equal(buf[lay.skel_idx], lay.skel_val):
                    continue
                msg = de(raw, typ)
                for fpath, (off, dt, n) in lay.fields.items():
                    got = np.frombuffer(raw, dt, n, off)
                    np.testing.assert_array_equal(got, _leaf(msg, fpath).astype(dt),
                                                  err_msg=f"{path} {topic} {fpath}")
                    checked += 1
    assert checked > 1000


def _sink_pair(typ, ts, ros1, wanted, use_header=True):
    de = ts.deserialize_ros1 if ros1 else ts.deserialize_cdr
    kw = dict(use_header=use_header, decode=lambda raw: de(raw, typ))
    return (TopicSink("t", typ, wanted, typestore=ts, ros1=ros1, **kw),
            TopicSink("t", typ, wanted, **kw))


def _wanted(typ):
    if typ.endswith("JointState"):
        return [("position", j) for j in ("j1", "j2", "j3", "j4", "jx")] + [("velocity", 2), ("effort", 3)]
    if typ.endswith("FluidPressure"):
        return [("fluid_pressure", None), ("variance", None)]
    if typ.endswith("Float64MultiArray"):
        return [("data", 0), ("data", 3)]
    return [("header.stamp.sec", None), ("data", None), ("x", None)]


def test_sink_bulk_equals_per_message_decoding_and_falls_back(bag_files):
    saw_fallback = saw_bulk = False
    for path in bag_files:
        for topic, (typ, ts, ros1, msgs) in _bag_messages(path).items():
            for use_header in (True, False):
                bulk, single = _sink_pair(typ, ts, ros1, _wanted(typ), use_header)
                for stamp, raw in msgs:
                    bulk.add(stamp, raw)
                    single.add(stamp, raw)
                sb, vb = bulk.result()
                ss, vs = single.result()
                np.testing.assert_array_equal(sb, ss, err_msg=f"{path} {topic}")
                np.testing.assert_array_equal(vb, vs, err_msg=f"{path} {topic}")
                saw_bulk |= bulk.n_bulk > 0
                saw_fallback |= bulk.n_bulk > 0 and bulk.n_single > 0
    assert saw_bulk and saw_fallback


def test_sink_values_are_the_map_rules_on_rosbags_messages(bag_files):
    """Independent of the sink: per-message rules on the deserialized message."""
    for path in bag_files[-2:]:
        for topic, (typ, ts, ros1, msgs) in _bag_messages(path).items():
            de = ts.deserialize_ros1 if ros1 else ts.deserialize_cdr
            bulk, _ = _sink_pair(typ, ts, ros1, _wanted(typ))
            for stamp, raw in msgs:
                bulk.add(stamp, raw)
            st, vals = bulk.result()
            for k, (stamp, raw) in enumerate(msgs):
                m = de(raw, typ)
                assert st[k] == header_stamp_ns(m)
                np.testing.assert_array_equal(vals[k], [field_value(m, f, s) for f, s in _wanted(typ)])


def test_a_message_rosbags_cannot_reproduce_has_no_layout():
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    m = T["sensor_msgs/msg/FluidPressure"](header=T["std_msgs/msg/Header"](
        stamp=T["builtin_interfaces/msg/Time"](sec=1, nanosec=2), frame_id="a"), fluid_pressure=1.0, variance=0.0)
    raw = bytearray(ts.serialize_cdr(m, m.__msgtype__))
    assert find_layout(bytes(raw), m.__msgtype__, ts, False) is not None
    raw[13] = 0x55        # a padding byte after the frame_id: rosbags would write 0 there
    assert find_layout(bytes(raw), m.__msgtype__, ts, False) is None


# ---------------------------------------------------------------- the MCAP chunk walk
def _mcap_files(tmp_path):
    files = [SAMPLES / "load_steps.mcap", SAMPLES / "p2p_empty.mcap"]
    if FIXTURES.is_dir():
        files += sorted(FIXTURES.rglob("*.mcap"))
    write_log(make_log(n=80), tmp_path / "h.mcap")
    write_log(make_log(n=80), tmp_path / "h_ros2")
    files += [tmp_path / "h.mcap", *sorted((tmp_path / "h_ros2").glob("*.mcap"))]
    return files


def test_chunk_walk_equals_the_mcap_library(tmp_path):
    from mcap.records import Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk, get_chunk_data_stream

    from hydrolog.io.mcaplog import _chunk_record, _walk_chunk

    walked = chunks = 0
    for path in _mcap_files(tmp_path):
        with open(path, "rb") as f:
            for rec in StreamReader(f, emit_chunks=True).records:
                if not isinstance(rec, Chunk):
                    continue
                chunks += 1
                recs = breakup_chunk(rec)
                lib = [(m.channel_id, m.log_time, m.data) for m in recs if isinstance(m, Message)]
                stream, n = get_chunk_data_stream(rec)
                data = stream.read(n) if n else b""
                w = _walk_chunk(data)
                if w is None:
                    continue
                p, cid, lt, length, others = w
                ours = [(int(c), int(t), data[q + 31:q + 9 + L]) for q, c, t, L in zip(p, cid, lt, length)]
                assert ours == lib, path
                assert [_chunk_record(data, *o) for o in others] == [m for m in recs if not isinstance(m, Message)]
                walked += 1
    assert walked == chunks >= 5


def test_chunk_walk_declines_other_records():
    from hydrolog.io.mcaplog import _walk_chunk

    assert _walk_chunk(b"\x08" + (10).to_bytes(8, "little") + b"\x00" * 10) is None    # a chunk index
    rec = b"\x05" + (22).to_bytes(8, "little") + b"\x00" * 22
    assert _walk_chunk(rec + rec[:5]) is None                                           # ends inside a record
    assert _walk_chunk(rec + rec)[0].tolist() == [0, 31]


def test_bulk_read_equals_library_read_of_the_sample_logs():
    """The whole read path on the sample MCAPs equals reading them with the bulk paths off."""
    import hydrolog.io.mcaplog as mcaplog
    import hydrolog.io.roscolumns as rc

    for name in ("load_steps.mcap", "p2p_empty.mcap"):
        fast = read_log(SAMPLES / name)
        saved = (mcaplog._walk_chunk, rc.find_layout)
        try:
            mcaplog._walk_chunk = lambda data: None
            rc.find_layout = lambda *a, **k: None
            slow = read_log(SAMPLES / name)
        finally:
            mcaplog._walk_chunk, rc.find_layout = saved
        assert list(fast.frame.columns) == list(slow.frame.columns)
        np.testing.assert_array_equal(fast.frame.to_numpy(), slow.frame.to_numpy())
