"""Compact columns (hydrolog.io.scaled): the values cantools gives, bit for bit, and a DataFrame of
them that behaves as the float64 one in every operation hydrolog uses."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hydrolog.io import Log
from hydrolog.io.candump import conversion, steps
from hydrolog.io.channelmap import ChannelSpec
from hydrolog.io.csvlog import write_csv_table
from hydrolog.io.scaled import ScaledArray, ScaledDtype, apply_steps, encode

#: DBC scalings met in practice (scale, offset), and map units on top (unit, map scale, map offset)
SCALINGS = [(1, 0), (1e-6, 0), (0.001, 0), (0.1, -40), (0.01, -273.15), (1 / 3, 0.5), (0.05, 0),
            (2.5e-5, -0.8192), (-0.5, 100), (3, -1000), (0.0625, 0), (1, 0.5)]
UNITS = [("1", 1.0, 0.0), ("bar", 1.0, 0.0), ("deg", 1.0, 0.0), ("mV", 1.0, 0.0), ("1", 0.5, 3.0)]


def _bits(v):
    return np.asarray(v, dtype=np.float64).view(np.int64)


def _signal(length: int, signed: bool, scale, offset):
    import cantools

    lo, hi = (-(2 ** (length - 1)), 2 ** (length - 1) - 1) if signed else (0, 2 ** length - 1)
    db = cantools.database.load_string(f'''VERSION ""
BS_:
BU_: A
BO_ 1 M: 8 A
 SG_ s : 0|{length}@1{"-" if signed else "+"} ({scale!r},{offset!r}) [0|0] "" A
''', "dbc")
    return db.get_message_by_name("M").get_signal_by_name("s"), lo, hi


def _table_values(sig, spec, raws):
    """What the reader's table holds: cantools' value of each raw, as float64, then to_si."""
    conv = conversion(sig)
    return spec.to_si(np.array([float(conv.raw_to_scaled(int(r))) for r in raws]))


@settings(max_examples=60, deadline=None)
@given(st.sampled_from([8, 16, 32]), st.booleans(), st.sampled_from(SCALINGS), st.sampled_from(UNITS),
       st.data())
def test_compact_column_is_cantools_value_bit_for_bit(length, signed, scaling, unit, data):
    sig, lo, hi = _signal(length, signed, *scaling)
    spec = ChannelSpec("x", unit=unit[0], signal="s", scale=unit[1], offset=unit[2])
    raws = data.draw(st.lists(st.integers(lo, hi), min_size=1, max_size=40) | st.just([lo, hi, 0, lo + 1, hi - 1]))
    v = _table_values(sig, spec, raws)
    nan_at = data.draw(st.lists(st.integers(0, len(v) - 1), max_size=3))
    v[nan_at] = np.nan                             # a dropout / out of range / unbridged
    arr = encode(v, steps(sig, spec))
    assert arr is not None                         # every realistic scaling is held compactly
    assert arr.raw.dtype.itemsize <= max(length // 8 * 2, 2)
    np.testing.assert_array_equal(_bits(arr.to_numpy()), _bits(v))
    np.testing.assert_array_equal(_bits(np.asarray(arr)), _bits(v))
    assert [_bits(arr[k]) for k in range(len(v))] == [_bits(x) for x in v]


@settings(max_examples=60, deadline=None)
@given(st.floats(-1e6, 1e6).filter(lambda x: abs(x) > 1e-12), st.floats(-1e9, 1e9),
       st.lists(st.integers(-2 ** 40, 2 ** 40), min_size=1, max_size=30), st.booleans())
def test_any_steps_either_give_back_every_value_or_keep_float64(scale, offset, raws, jitter):
    st_ = (("*", scale), ("+", offset))
    v = apply_steps(np.array(raws), st_)
    if jitter:
        v = v + 1e-3 * np.arange(len(v))       # values off the grid (as interpolated ones)
    arr = encode(v, st_)
    if arr is not None:
        np.testing.assert_array_equal(_bits(arr.to_numpy()), _bits(v))


def test_values_off_the_grid_and_odd_nans_stay_float64():
    st_ = (("*", 1e-6), ("+", 0.0))
    v = np.arange(10) * 1e-6
    assert encode(v, st_) is not None
    assert encode(v + 0.5e-6, st_) is None                 # between two raw values
    w = v.copy()
    w[3] = -0.0                                            # raw 0 gives +0.0, not -0.0
    assert encode(w, st_) is None
    w = v.copy()
    w.view(np.int64)[4] = 0x7FF8000000000001               # a NaN with a payload
    assert encode(w, st_) is None
    assert encode(np.array([2.0 ** 60]), ()) is None        # beyond float64's exact integers
    assert encode(np.array([np.inf]), ()) is None


def test_narrowest_dtype_and_a_spare_for_nan():
    a = encode(np.array([0.0, 255.0]), ())
    assert a.raw.dtype == np.int16                         # uint8 holds 0..255 but leaves no spare
    assert a.raw.dtype.itemsize == 2 and a.dtype.na not in (0, 255)
    assert encode(np.array([0.0, 254.0]), ()).raw.dtype == np.uint8
    assert encode(np.array([-128.0, 127.0]), ()).raw.dtype == np.int16
    assert encode(np.array([-127.0, 127.0, np.nan]), ()).raw.dtype == np.int8
    assert encode(np.array([np.nan, np.nan]), ()).isna().all()


def _frames(n=500, seed=0):
    """(compact frame, the same values as float64) with lab4dof's scalings, NaNs and an extra column."""
    rng = np.random.default_rng(seed)
    plain = {"t": np.arange(n) * 0.025}
    compact = dict(plain)
    for c, st_, lo, hi in (("q1", (("*", 1e-6), ("+", 0.0)), -1_500_000, 1_500_000),
                           ("pa1", (), 0, 25_000_000), ("u1", (("*", 0.001), ("+", 0.0)), -10_000, 10_000),
                           ("ps", (("*", 1.0), ("+", 0.0), ("*", 1e5)), 70, 90)):
        v = apply_steps(rng.integers(lo, hi, n), st_)
        v[rng.integers(0, n, 5)] = np.nan
        plain[c] = v
        compact[c] = encode(v, st_)
        assert isinstance(compact[c], ScaledArray)
    plain["m_hat"] = compact["m_hat"] = rng.normal(2, 0.5, n)
    return pd.DataFrame(compact, copy=False), pd.DataFrame(plain)


def _assert_same(a, b):
    """The same columns, index and float64 values bit for bit."""
    assert list(a.columns) == list(b.columns)
    assert a.index.equals(b.index)
    np.testing.assert_array_equal(_bits(a.to_numpy(float)), _bits(b.to_numpy(float)))
    pd.testing.assert_frame_equal(a.astype(float), b, check_exact=True)


def test_frame_operations_hydrolog_uses_equal_the_float64_frames(tmp_path):
    fc, fp = _frames()
    assert isinstance(fc["q1"].dtype, ScaledDtype) and fc["t"].dtype == np.float64
    cols = ["q1", "pa1", "u1"]
    np.testing.assert_array_equal(_bits(fc[cols].to_numpy(float)), _bits(fp[cols].to_numpy(float)))
    np.testing.assert_array_equal(_bits(fc["q1"].to_numpy(float)), _bits(fp["q1"].to_numpy(float)))
    assert fc.to_numpy().dtype == np.float64
    mask = fp["q1"].to_numpy() > 0
    for op in (lambda f: f.iloc[100:250], lambda f: f[mask], lambda f: f.loc[mask, ["t", "u1"]],
               lambda f: f.iloc[::-3].reset_index(drop=True), lambda f: f.copy(),
               lambda f: f.assign(t=f["t"] - 1.0), lambda f: pd.concat([f.iloc[:100], f.iloc[300:]]),
               lambda f: pd.concat([f, f], ignore_index=True),
               lambda f: pd.concat([f.drop(columns=["m_hat"]), f[["m_hat"]] * 2], axis=1),
               lambda f: f.dropna(), lambda f: f.sort_values("q1"), lambda f: f.where(f > 0),
               lambda f: f.diff(), lambda f: np.abs(f), lambda f: f - f.iloc[0], lambda f: f.shift(2),
               lambda f: f.describe()):
        _assert_same(op(fc), op(fp))
    assert fc["q1"].iloc[7] == fp["q1"].iloc[7] and fc.iloc[3].equals(fp.iloc[3])
    assert (fc["pa1"] > 1e7).equals(fp["pa1"] > 1e7)
    assert fc["u1"].isna().equals(fp["u1"].isna())
    for red in ("max", "min", "mean", "std", "sum", "median"):
        assert _bits(getattr(fc["q1"], red)()) == _bits(getattr(fp["q1"], red)())
    assert _bits(np.nanmax(fc["q1"])) == _bits(np.nanmax(fp["q1"]))
    mixed = pd.concat([fc, fp], ignore_index=True)             # compact beside float64: float64
    assert mixed["q1"].dtype == np.float64
    _assert_same(mixed, pd.concat([fp, fp], ignore_index=True))
    assert Log(fc).block("q").tobytes() == Log(fp).block("q").tobytes()
    assert fc.memory_usage(index=False).sum() < 0.65 * fp.memory_usage(index=False).sum()
    # the CSV writer's bytes, and pandas' own
    write_csv_table(fc, tmp_path / "c.csv")
    write_csv_table(fp, tmp_path / "p.csv")
    assert (tmp_path / "c.csv").read_bytes() == (tmp_path / "p.csv").read_bytes()
    assert fc.to_csv(index=False, float_format="%.17g") == fp.to_csv(index=False, float_format="%.17g")


def test_setting_values_the_column_cannot_hold_raises():
    fc, fp = _frames(50)
    fc.loc[3:5, "q1"] = np.nan                             # a dropout: held
    fp.loc[3:5, "q1"] = np.nan
    fc.loc[6, "q1"] = 0.25                                 # on the grid: held
    fp.loc[6, "q1"] = 0.25
    _assert_same(fc, fp)
    with pytest.raises(TypeError, match="cannot hold"):
        fc.loc[7, "q1"] = 0.1234567891
    fc["q1"] = fc["q1"].to_numpy() * 1.5                   # a whole new column: float64
    assert fc["q1"].dtype == np.float64
