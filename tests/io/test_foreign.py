"""Files written by other tools (rosbags Writer, mcap_ros2's writer, python-can), no hydrolog writer.

They carry JointState and FluidPressure the way a ROS driver publishes them: asynchronous
topics, header stamps that differ from record time, joint names in another order.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from hydrolog.errors import LogReadError
from hydrolog.io import read_log

JOINTS = ["j1", "j2", "j3", "j4"]
N = 120
DT_NS = 25_000_000
T0_NS = 1_700_000_000_000_000_000


def _signals():
    k = np.arange(N)
    q = np.stack([0.3 * np.sin(0.05 * (i + 1) * k) for i in range(4)], axis=1)
    pa = 4e6 + 1e5 * np.stack([np.cos(0.03 * (i + 1) * k) for i in range(4)], axis=1)
    pb = 2e6 + 1e5 * np.stack([np.sin(0.02 * (i + 1) * k) for i in range(4)], axis=1)
    return q, pa, pb


def _ros_messages(typestore, ros1=False):
    """(topic, msgtype, record ns, msg): joints published in reverse name order; pressures 5 ms
    after the angles, with header stamps equal to the angles' stamps."""
    T = typestore.types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    q, pa, pb = _signals()
    out = []
    for k in range(N):
        st = T0_NS + k * DT_NS
        hk = {"seq": k} if ros1 else {}
        hdr = Header(stamp=Time(sec=st // 10**9, nanosec=st % 10**9), frame_id="", **hk)
        out.append(("/joint_states", "sensor_msgs/msg/JointState", st + 1_000_000,
                    T["sensor_msgs/msg/JointState"](header=hdr, name=JOINTS[::-1],
                                                    position=q[k, ::-1].copy(),
                                                    velocity=np.zeros(4), effort=np.zeros(0))))
        for i, j in enumerate(JOINTS):
            for side, arr in (("a", pa), ("b", pb)):
                out.append((f"/hydraulics/{j}/pressure_{side}", "sensor_msgs/msg/FluidPressure",
                            st + 5_000_000,
                            T["sensor_msgs/msg/FluidPressure"](header=hdr, fluid_pressure=arr[k, i],
                                                               variance=0.0)))
    return out


def _check(log, q, pa, pb):
    np.testing.assert_array_equal(log.block("q"), q)
    np.testing.assert_array_equal(log.block("pa"), pa)
    np.testing.assert_array_equal(log.block("pb"), pb)
    np.testing.assert_allclose(np.diff(log.t), DT_NS / 1e9, rtol=1e-12)
    assert log.meta.start_time == pytest.approx(T0_NS / 1e9)


def _write_rosbags(path, writer, typestore, ros1):
    with writer as w:
        conns = {}
        for topic, typ, rec, msg in _ros_messages(typestore, ros1):
            if topic not in conns:
                conns[topic] = w.add_connection(topic, typ, typestore=typestore)
            data = typestore.serialize_ros1(msg, typ) if ros1 else typestore.serialize_cdr(msg, typ)
            w.write(conns[topic], rec, data)


def test_ros1_bag_from_rosbags_writer(tmp_path):
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    path = tmp_path / "rig.bag"
    _write_rosbags(path, Writer(path), ts, ros1=True)
    _check(read_log(path), *_signals())


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_ros2_bag_from_rosbags_writer(tmp_path, storage):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    path = tmp_path / f"rig_{storage}"
    plugin = StoragePlugin.SQLITE3 if storage == "sqlite3" else StoragePlugin.MCAP
    _write_rosbags(path, Writer(path, version=9, storage_plugin=plugin), ts, ros1=False)
    log = read_log(path)
    _check(log, *_signals())
    assert log.meta.format == "ros2"


def test_record_time_option_interpolates_onto_the_angle_clock(tmp_path):
    """recipes/maps/ros_record_time.toml (time.source = record): pressures recorded 4 ms after
    the angles are interpolated onto the angles' record times."""
    from rosbags.rosbag2 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    path = tmp_path / "rig"
    _write_rosbags(path, Writer(path, version=9), ts, ros1=False)
    log = read_log(path, "ros_record_time")
    q, pa, pb = _signals()
    np.testing.assert_array_equal(log.block("q"), q)
    # angle rows at k*dt + 1 ms, pressures at k*dt + 5 ms: 0.84 of the way back to the sample
    # before (first row: held, 4 ms before the first pressure sample)
    w = 21.0 / 25.0
    expect = pa[:-1] * (1 - w) + pa[1:] * w
    np.testing.assert_allclose(log.block("pa")[1:], expect, rtol=1e-12)
    np.testing.assert_array_equal(log.block("pa")[0], pa[0])


def _mcap_ros2_file(path):
    from mcap_ros2.writer import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    q, pa, pb = _signals()
    with open(path, "wb") as f:
        w = Writer(f)
        js = w.register_msgdef("sensor_msgs/msg/JointState",
                               ts.generate_msgdef("sensor_msgs/msg/JointState", ros_version=2)[0])
        fp = w.register_msgdef("sensor_msgs/msg/FluidPressure",
                               ts.generate_msgdef("sensor_msgs/msg/FluidPressure", ros_version=2)[0])
        for k in range(N):
            st = T0_NS + k * DT_NS
            hdr = {"stamp": {"sec": st // 10**9, "nanosec": st % 10**9}, "frame_id": "arm"}
            w.write_message("/joint_states", js, {"header": hdr, "name": JOINTS,
                                                  "position": q[k].tolist(), "velocity": [],
                                                  "effort": []}, log_time=st + 2_000_000)
            for i, j in enumerate(JOINTS):
                w.write_message(f"/hydraulics/{j}/pressure_a", fp,
                                {"header": hdr, "fluid_pressure": pa[k, i], "variance": 0.0},
                                log_time=st + 3_000_000)
                w.write_message(f"/hydraulics/{j}/pressure_b", fp,
                                {"header": hdr, "fluid_pressure": pb[k, i], "variance": 0.0},
                                log_time=st + 3_000_000)
        w.finish()


def test_mcap_from_mcap_ros2_writer(tmp_path):
    path = tmp_path / "rig.mcap"
    _mcap_ros2_file(path)
    log = read_log(path)
    _check(log, *_signals())
    assert log.meta.format == "mcap"


def test_mcap_json_channels(tmp_path):
    """JSON-encoded MCAP (Foxglove's other common encoding), written with mcap's plain Writer."""
    from mcap.writer import Writer

    q, pa, pb = _signals()
    path = tmp_path / "json.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("sensor_msgs/msg/JointState", "jsonschema", b"{}")
        pid = w.register_schema("sensor_msgs/msg/FluidPressure", "jsonschema", b"{}")
        cj = w.register_channel("/joint_states", "json", sid)
        cp = {(j, s): w.register_channel(f"/hydraulics/{j}/pressure_{s}", "json", pid)
              for j in JOINTS for s in "ab"}
        for k in range(N):
            st = T0_NS + k * DT_NS
            hdr = {"stamp": {"sec": st // 10**9, "nanosec": st % 10**9}}
            w.add_message(cj, log_time=st, publish_time=st, data=json.dumps(
                {"header": hdr, "name": JOINTS, "position": q[k].tolist()}).encode())
            for i, j in enumerate(JOINTS):
                for s, arr in (("a", pa), ("b", pb)):
                    w.add_message(cp[(j, s)], log_time=st, publish_time=st, data=json.dumps(
                        {"header": hdr, "fluid_pressure": float(arr[k, i])}).encode())
        w.finish()
    _check(read_log(path), q, pa, pb)


def test_missing_joint_name_is_reported_and_fails_when_required(tmp_path):
    """A JointState without the joint 'j4' the map asks for: q4 is required, so reading fails."""
    from mcap_ros2.writer import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    path = tmp_path / "three.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        js = w.register_msgdef("sensor_msgs/msg/JointState",
                               ts.generate_msgdef("sensor_msgs/msg/JointState", ros_version=2)[0])
        for k in range(5):
            w.write_message("/joint_states", js, {"header": {"stamp": {"sec": k, "nanosec": 0}},
                                                  "name": JOINTS[:3], "position": [0.1, 0.2, 0.3]},
                            log_time=k * 10**9)
        w.finish()
    with pytest.raises(LogReadError, match=r"missing channels q4 \(/joint_states\).*"
                                           r"/joint_states \(sensor_msgs/msg/JointState, 5 msgs\)"):
        read_log(path)


def test_can_log_from_python_can_with_async_frames(tmp_path):
    """candump written by python-can directly: pressures 10 ms after angles, an unknown id."""
    import can
    import cantools

    from hydrolog.io.channelmap import DBC_DIR

    db = cantools.database.load_file(str(DBC_DIR / "lab4dof.dbc"))
    q, pa, pb = _signals()
    path = tmp_path / "bus.log"
    w = can.Logger(str(path))
    for k in range(N):
        ts = 100.0 + k * 0.025
        for name, sig in (("JointAngles12", {"q1": q[k, 0], "q2": q[k, 1]}),
                          ("JointAngles34", {"q3": q[k, 2], "q4": q[k, 3]})):
            m = db.get_message_by_name(name)
            w.on_message_received(can.Message(timestamp=ts, arbitration_id=m.frame_id,
                                              is_extended_id=False, data=m.encode(sig)))
        for i in range(4):
            m = db.get_message_by_name(f"Pressures{i + 1}")
            w.on_message_received(can.Message(timestamp=ts + 0.010, arbitration_id=m.frame_id,
                                              is_extended_id=False,
                                              data=m.encode({f"pa{i + 1}": pa[k, i],
                                                             f"pb{i + 1}": pb[k, i]})))
        w.on_message_received(can.Message(timestamp=ts, arbitration_id=0x7FF, is_extended_id=False,
                                          data=b"\x00"))
    w.stop()
    log = read_log(path)
    np.testing.assert_allclose(log.block("q"), q, atol=5e-7)
    # rows at the angle frames; pressures interpolated 10 ms back (first row: held)
    w_ = 15.0 / 25.0
    expect = pa[:-1] * (1 - w_) + pa[1:] * w_
    np.testing.assert_allclose(log.block("pa")[1:], expect, atol=1.0)
    assert any("0x7FF" in i for i in log.meta.issues)
    assert log.meta.start_time == pytest.approx(100.0)


def test_python_can_csv_is_told_apart_from_hydrolog_csv(tmp_path):
    """python-can's own CSV format (header timestamp,arbitration_id,...) goes to the CAN reader."""
    import can

    from hydrolog.io import write_log
    from hydrolog.io.registry import detect_format

    from .conftest import make_log, same_table

    log = make_log(n=40, extra=False, start_time=0.0)
    src = tmp_path / "bus.log"
    write_log(log, src)
    dst = tmp_path / "bus.csv"
    w = can.Logger(str(dst))
    for m in can.LogReader(str(src)):
        w.on_message_received(m)
    w.stop()
    assert detect_format(dst) == "can"
    same_table(log, read_log(dst), exact=False)
