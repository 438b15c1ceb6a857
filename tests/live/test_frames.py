"""The per-frame DBC fast path (hydrolog/live/frames.py) against cantools itself: every message
and signal of every packaged DBC and of a DBC of awkward layouts, on random frames and values."""

import math

import cantools
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hydrolog.errors import LiveError
from hydrolog.io.channelmap import DBC_DIR
from hydrolog.live.adapter import CanCodec
from hydrolog.live.frames import FrameLayout

#: layouts the packaged DBCs do not have: big-endian, odd bit positions and lengths, unsigned,
#: offsets, a 64-bit field, choices, unused bits; plus what the path must decline (a float
#: signal, a multiplexed message)
AWKWARD_DBC = '''VERSION ""

NS_ :

BS_:

BU_: A B

BO_ 100 Motorola: 8 A
 SG_ m12 : 7|12@0- (0.5,-3) [-1000|1000] "V" B
 SG_ m5 : 11|5@0+ (1,0) [0|31] "" B
 SG_ m16 : 39|16@0- (0.01,0) [-300|300] "rad" B

BO_ 101 Odd: 6 A
 SG_ o3 : 1|3@1+ (1,0) [0|7] "" B
 SG_ o13 : 4|13@1- (0.25,10) [-1000|1000] "Pa" B
 SG_ o20 : 24|20@1+ (2,0) [0|2000000] "Pa" B

BO_ 102 Mixed: 8 A
 SG_ le : 0|16@1- (1,0) [-32768|32767] "" B
 SG_ be : 23|16@0+ (1,0) [0|65535] "" B

BO_ 103 Wide: 8 A
 SG_ w64 : 0|64@1- (1,0) [-9223372036854775808|9223372036854775807] "" B

BO_ 104 Floaty: 8 A
 SG_ f32 : 0|32@1- (1,0) [0|0] "" B

BO_ 105 Muxed: 8 A
 SG_ sel M : 0|8@1+ (1,0) [0|255] "" B
 SG_ a m0 : 8|16@1- (1,0) [-100|100] "" B
 SG_ b m1 : 8|16@1- (1,0) [-100|100] "" B

BO_ 106 Sparse: 3 A
 SG_ s8 : 8|8@1- (1,0) [-128|127] "" B

SIG_VALTYPE_ 104 f32 : 1;

VAL_ 101 o3 7 "NaN" ;
VAL_ 106 s8 -128 "NaN" ;
'''


def _databases(tmp_path_factory):
    dbs = [cantools.database.load_file(str(p)) for p in sorted(DBC_DIR.glob("*.dbc"))]
    path = tmp_path_factory.mktemp("dbc") / "awkward.dbc"
    path.write_text(AWKWARD_DBC)
    return dbs + [cantools.database.load_file(str(path))]


@pytest.fixture(scope="module")
def messages(tmp_path_factory):
    return [m for db in _databases(tmp_path_factory) for m in db.messages]


def _same(a, b):
    """Equal as cantools means it: the same number, or the same named value."""
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return type(a) is type(b) and a == b
    return type(a) is type(b) and (a.name, a.value) == (b.name, b.value)


def test_the_path_takes_every_integer_layout_and_declines_floats_and_multiplexing(messages):
    assert messages and any(m.name == "ValveCommand" for m in messages)
    for m in messages:
        lay = FrameLayout.of(m)
        declined = m.is_multiplexed() or any(s.is_float for s in m.signals)
        assert (lay is None) == declined, m.name


def _laid_out(messages):
    """(message, its FrameLayout) for every message the fast path takes."""
    for m in messages:
        lay = FrameLayout.of(m)
        if lay is not None:
            yield m, lay


@settings(max_examples=60, deadline=None)
@given(st.data())
def test_decode_equals_cantools_on_random_frames(messages, data):
    for m, lay in _laid_out(messages):
        frame = data.draw(st.binary(min_size=m.length, max_size=m.length))
        want = m.decode(frame, decode_choices=True, scaling=True)
        got = lay.decode(frame)
        assert list(want) == list(lay.names)
        for name, v in zip(lay.names, got):
            assert _same(v, want[name]), (m.name, name, v, want[name])


def _value(data, s):
    """A scaled value for signal s: mostly inside its range, sometimes on its edges or beyond."""
    lo = float(s.minimum) if s.minimum is not None else -1e6
    hi = float(s.maximum) if s.maximum is not None else 1e6
    kind = data.draw(st.sampled_from(["in", "in", "in", "edge", "out", "raw"]))
    if kind == "in":
        return data.draw(st.floats(min_value=lo, max_value=hi, allow_nan=False))
    if kind == "edge":
        return data.draw(st.sampled_from([float(lo), float(hi), lo - abs(s.scale) * 1e-6, hi + abs(s.scale) * 2e-6]))
    if kind == "out":
        return data.draw(st.sampled_from([lo - abs(hi - lo) - 1.0, hi + abs(hi - lo) + 1.0, math.nan, math.inf]))
    raw = data.draw(st.integers(min_value=-(1 << (s.length - 1)) if s.is_signed else 0,
                                max_value=((1 << (s.length - 1)) - 1) if s.is_signed else (1 << s.length) - 1))
    return float(raw * s.scale + s.offset)


def _cantools_encode(m, values, strict):
    try:
        return m.encode(dict(zip([s.name for s in m.signals], values)), scaling=True, padding=True, strict=strict)
    except Exception as err:  # noqa: BLE001 - cantools raises several kinds
        return err


@settings(max_examples=50, deadline=None)
@given(st.data())
def test_encode_equals_cantools_or_steps_aside(messages, data):
    for m, lay in _laid_out(messages):
        values = [_value(data, s) for s in m.signals]
        for strict in (True, False):
            want = _cantools_encode(m, values, strict)
            got = lay.encode(values, strict=strict)
            if got is not None:
                assert got == want, (m.name, values, strict)
            # finite values inside the range, off every named raw value: the path never steps aside
            inside = all(math.isfinite(v) and (s.minimum is None or v >= s.minimum)
                         and (s.maximum is None or v <= s.maximum)
                         and int(s.conversion.numeric_scaled_to_raw(v)) not in (s.choices or {})
                         for s, v in zip(m.signals, values))
            fits = all(math.isfinite(v) and _fits(s, s.conversion.numeric_scaled_to_raw(v)) for s, v in zip(m.signals, values))
            if inside and fits:
                assert got is not None, (m.name, values)


def _fits(s, raw):
    lo = -(1 << (s.length - 1)) if s.is_signed else 0
    hi = ((1 << (s.length - 1)) - 1) if s.is_signed else (1 << s.length) - 1
    return lo <= raw <= hi


def _cantools_codec(codec: CanCodec) -> CanCodec:
    """The same codec with the fast path switched off (cantools for every frame)."""
    import copy

    slow = copy.copy(codec)
    slow._layouts = {fid: None for fid in codec._layouts}
    slow._command_layout = None
    return slow


@settings(max_examples=40, deadline=None)
@given(u=st.lists(st.floats(min_value=-40.0, max_value=40.0), min_size=4, max_size=4),
       q=st.floats(min_value=-3.0, max_value=3.0), p=st.floats(min_value=-1e9, max_value=1e9))
def test_codec_gives_what_cantools_gives(codec, u, q, p):
    slow = _cantools_codec(codec)
    values = {f"{k}{i}": q * i for k in ("q", "qref") for i in range(1, 5)}
    values.update({f"{k}{i}": p / i for k in ("pa", "pb") for i in range(1, 5)}, ps=p)
    frames = codec.encode_sensors(values)
    assert frames == slow.encode_sensors(values)
    for fid, data in frames:
        np.testing.assert_array_equal(list(codec.decode(fid, data).values()), list(slow.decode(fid, data).values()))
    try:
        want = slow.encode_command(u)
    except LiveError as err:
        with pytest.raises(LiveError, match="cannot encode valve command") as got:
            codec.encode_command(u)
        assert str(got.value) == str(err)
        return
    data = codec.encode_command(u)
    assert data == want
    np.testing.assert_array_equal(codec.decode_command(data), slow.decode_command(data))


def test_named_raw_value_decodes_to_nan_on_both_paths(codec):
    slow = _cantools_codec(codec)
    nan_frame = (-2147483648).to_bytes(4, "little", signed=True) * 2
    fid = codec.db.get_message_by_name("Pressures1").frame_id
    for c in (codec, slow):
        v = c.decode(fid, nan_frame)
        assert math.isnan(v["pa1"]) and math.isnan(v["pb1"])
