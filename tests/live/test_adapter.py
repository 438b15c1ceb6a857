"""Frames <-> samples through the DBC: routes, scaling round trips, bad lengths, one sample per period."""

import cantools
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hydrolog.errors import ConfigError, LiveError
from hydrolog.live.adapter import (CanCodec, FrameError, SampleAssembler, assemble_sample, routes_from_dbc)


def _values(rng, n=4):
    v = {}
    for i in range(1, n + 1):
        v[f"q{i}"] = rng.uniform(-1.5, 1.5)
        v[f"qref{i}"] = rng.uniform(-1.5, 1.5)
        v[f"pa{i}"] = rng.uniform(0.3e6, 8e6)
        v[f"pb{i}"] = rng.uniform(0.3e6, 8e6)
    v["ps"] = rng.uniform(7e6, 8.5e6)
    return v


def test_codec_routes_every_channel_of_the_lab_dbc(codec):
    chans = {r.channel for r in codec.routes}
    for k in ("q", "pa", "pb", "qref", "u"):
        assert {f"{k}{i}" for i in range(1, 5)} <= chans
    assert "ps" in chans and codec.has_ps and codec.has_qref
    assert codec.command.name == "ValveCommand"
    assert codec.command.frame_id not in codec.sensor_ids
    assert codec.reference_ids < codec.sensor_ids


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_sensor_frames_round_trip_within_the_dbc_step(codec, seed):
    v = _values(np.random.default_rng(seed))
    got = {}
    for fid, data in codec.encode_sensors(v):
        got.update(codec.decode(fid, data))
    assert set(got) == set(v)
    for ch, x in v.items():
        step = 1e-6 if ch.startswith("q") else 1.0  # rad/bit, Pa/bit (the DBC's comments)
        assert abs(got[ch] - x) <= 0.5 * step + 1e-12 * abs(x), ch


@settings(max_examples=40, deadline=None)
@given(u=st.lists(st.floats(-10, 10), min_size=4, max_size=4))
def test_command_round_trip_within_a_millivolt(codec, u):
    back = codec.decode_command(codec.encode_command(u))
    np.testing.assert_allclose(back, u, atol=0.5e-3 + 1e-12)


def test_command_outside_the_dbc_range_is_a_live_error(codec):
    with pytest.raises(LiveError, match="cannot encode valve command"):
        codec.encode_command([40.0, 0, 0, 0])


def test_short_frame_is_a_frame_error_naming_it(codec):
    fid, data = codec.encode_sensors(_values(np.random.default_rng(1)))[2]
    with pytest.raises(FrameError, match=r"has 7 bytes, the DBC says 8"):
        codec.decode(fid, data[:-1])


def test_nan_choice_decodes_as_no_value(codec):
    msg = codec.db.get_message_by_name("JointAngles12")
    data = (-(2**31)).to_bytes(4, "little", signed=True) + (123456).to_bytes(4, "little", signed=True)
    out = codec.decode(msg.frame_id, data)
    assert np.isnan(out["q1"])
    np.testing.assert_allclose(out["q2"], 0.123456, rtol=0, atol=1e-15)


def test_assembler_gives_what_the_plain_function_gives(codec, rig):
    rng = np.random.default_rng(5)
    asm = SampleAssembler(codec, rig.sample_time)
    for k in range(3):
        v = _values(rng)
        frames = codec.encode_sensors(v)
        merged, out = {}, None
        for j, (fid, data) in enumerate(frames):
            d = codec.decode(fid, data)
            merged.update(d)
            out = asm.push(fid, d)
            if j < len(frames) - 1:
                assert out is None  # one sample per period: only the last frame completes it
        ref = assemble_sample(merged, 4, k * rig.sample_time)
        assert out.t == ref.t == pytest.approx(k * 0.025)
        for f in ("q", "pa", "pb", "qref"):
            np.testing.assert_array_equal(getattr(out, f), getattr(ref, f))
        assert out.ps == ref.ps


def test_a_lost_frame_drops_the_period_and_keeps_the_clock(codec, rig):
    rng = np.random.default_rng(6)
    asm = SampleAssembler(codec, rig.sample_time, clock="count")
    frames = codec.encode_sensors(_values(rng))
    for fid, data in frames[:-1]:  # period 0 loses its last frame
        assert asm.push(fid, codec.decode(fid, data)) is None
    out = None
    for fid, data in codec.encode_sensors(_values(rng)):
        out = asm.push(fid, codec.decode(fid, data))
    assert asm.incomplete == 1
    assert out is not None and out.t == pytest.approx(rig.sample_time)


def test_timestamp_clock_counts_silent_periods(codec, rig):
    rng = np.random.default_rng(7)
    asm = SampleAssembler(codec, rig.sample_time, clock="timestamp")
    ts = []
    for ts0 in (100.0, 100.025, 100.1):  # two periods silent before the third
        for fid, data in codec.encode_sensors(_values(rng)):
            out = asm.push(fid, codec.decode(fid, data), ts0 + 1e-4)
        ts.append(out.t)
    np.testing.assert_allclose(ts, [0.0, 0.025, 0.1])


def test_reference_frames_are_optional_only_when_observing(codec, rig):
    rng = np.random.default_rng(8)
    frames = [(f, d) for f, d in codec.encode_sensors(_values(rng)) if f not in codec.reference_ids]
    strict = SampleAssembler(codec, rig.sample_time)
    loose = SampleAssembler(codec, rig.sample_time, require_reference=False)
    outs = [(strict.push(f, codec.decode(f, d)), loose.push(f, codec.decode(f, d))) for f, d in frames]
    assert all(a is None for a, _ in outs)
    sample = outs[-1][1]
    assert sample is not None
    np.testing.assert_array_equal(sample.qref, sample.q)  # no reference on the bus: qref := q


DBC_BAD_UNIT = """VERSION ""
BS_:
BU_: A
BO_ 1 M: 2 A
 SG_ q1 : 0|16@1- (0.001,0) [-32|32] "furlong" A
"""

DBC_NO_PRESSURE = """VERSION ""
BS_:
BU_: A
BO_ 1 Angles: 8 A
 SG_ q1 : 0|16@1- (0.0001,0) [-3|3] "rad" A
 SG_ q2 : 16|16@1- (0.0001,0) [-3|3] "rad" A
 SG_ q3 : 32|16@1- (0.0001,0) [-3|3] "rad" A
 SG_ q4 : 48|16@1- (0.0001,0) [-3|3] "rad" A
"""


def test_unknown_unit_names_the_signal():
    db = cantools.database.load_string(DBC_BAD_UNIT, "dbc")
    with pytest.raises(ConfigError, match=r"M\.q1: unknown unit 'furlong'"):
        routes_from_dbc(db, 4)


def test_dbc_without_pressures_names_what_is_missing():
    db = cantools.database.load_string(DBC_NO_PRESSURE, "dbc")
    with pytest.raises(ConfigError, match=r"no DBC signal for pa1, pa2"):
        CanCodec(db, 4, source="x.dbc")


def test_unreadable_dbc_is_a_config_error(tmp_path):
    p = tmp_path / "bad.dbc"
    p.write_text("BO_ this is not a dbc")
    with pytest.raises(ConfigError, match="not a readable DBC"):
        CanCodec.from_dbc(p)


def test_channel_map_routes_equal_the_name_routes(rig):
    from hydrolog.live.config import load_live_config
    from hydrolog.live.session import make_codec

    by_map = make_codec(rig, load_live_config(), channel_map="can_default")
    by_name = make_codec(rig, load_live_config())
    key = lambda c: sorted((r.channel, r.message, r.signal, r.factor) for r in c.routes  # noqa: E731
                           if r.channel != "m_true")
    assert key(by_map) == key(by_name) and len(key(by_name)) == 21
    assert by_map.sensor_ids == by_name.sensor_ids


def test_map_signal_in_two_messages_must_name_the_message():
    from hydrolog.io.channelmap import parse_channel_map
    from hydrolog.live.adapter import routes_from_map

    db = cantools.database.load_string(DBC_NO_PRESSURE.replace("BO_ 1 Angles: 8 A",
                                                               "BO_ 2 Copy: 2 A\n SG_ q1 : 0|16@1- (0.0001,0) [-3|3] \"rad\" A\n\nBO_ 1 Angles: 8 A"), "dbc")
    cmap = parse_channel_map({"name": "m", "joints": ["a", "b", "c", "d"],
                              "channels": [{"channel": "q1", "signal": "q1", "unit": "rad"}]}, "m.toml")
    with pytest.raises(ConfigError, match=r"signal q1 \(for q1\) is in 2 DBC messages: .*name the message"):
        routes_from_map(cmap, db)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), data=st.data())
def test_frame_order_within_a_period_does_not_matter(codec, rig, seed, data):
    rng = np.random.default_rng(seed)
    periods = [codec.encode_sensors(_values(rng)) for _ in range(3)]
    in_order, shuffled = SampleAssembler(codec, rig.sample_time), SampleAssembler(codec, rig.sample_time)
    for frames in periods:
        perm = data.draw(st.permutations(frames))
        a = [in_order.push(f, codec.decode(f, d)) for f, d in frames]
        b = [shuffled.push(f, codec.decode(f, d)) for f, d in perm]
        assert all(x is None for x in a[:-1] + b[:-1])
        for fld in ("q", "pa", "pb", "qref"):
            np.testing.assert_array_equal(getattr(a[-1], fld), getattr(b[-1], fld))
        assert a[-1].t == b[-1].t and a[-1].ps == b[-1].ps


@pytest.mark.parametrize("channel", [None, "vcan0", 3, ("a", ["b"])])
def test_frame_message_deep_copy_is_python_cans(channel):
    """The lean deep copy gives what python-can's Message.__deepcopy__ gives, and shares nothing."""
    import copy

    import can

    from hydrolog.live.adapter import frame_message

    fm = frame_message(0x1ABCDE, b"\x01\x02\x03", extended=True)
    fm.timestamp, fm.channel, fm.is_rx = 12.5, channel, False
    ref = can.Message(timestamp=12.5, arbitration_id=0x1ABCDE, data=b"\x01\x02\x03", is_extended_id=True,
                      channel=channel, is_rx=False)
    got, want = copy.deepcopy(fm), copy.deepcopy(ref)
    assert got.equals(want, timestamp_delta=0.0) and got.channel == want.channel
    assert got.data is not fm.data and type(got.data) is bytearray
    if isinstance(channel, tuple):
        assert got.channel is not fm.channel and got.channel[1] is not fm.channel[1]
