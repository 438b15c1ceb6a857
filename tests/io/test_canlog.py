"""CAN specifics: DBC scaling and dropout choice, chunked accumulation, frames the DBC lacks."""

from __future__ import annotations

import tempfile

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hydrolog.io import read_log, write_log
from hydrolog.io.canlog import CHUNK_ROWS, _Chunked, load_dbc
from hydrolog.io.channelmap import load_channel_map

from .conftest import can_tolerance, make_log


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 5 * CHUNK_ROWS // 2), st.integers(1, 5), st.booleans(), st.booleans(),
       st.integers(1, CHUNK_ROWS + 7))
def test_chunked_accumulator_equals_a_plain_array(n, width, spill, finish, step):
    rng = np.random.default_rng(n)
    rows = rng.normal(size=(n, width))
    with tempfile.TemporaryFile() as f:
        acc = _Chunked(width, f if spill else None)
        for r in rows[:step]:
            acc.append(r)
        for k in range(step, n, step):               # blocks of rows across chunk boundaries
            acc.extend(rows[k:k + step])
        if finish:
            acc.finish()
            assert acc.n == 0 or not spill           # spilled: nothing left in memory
        assert len(acc) == n
        lo, hi = n // 3, n // 3 + step                 # a block of rows, as the assembly reads it
        for j in range(width):
            np.testing.assert_array_equal(acc.column(j), rows[:, j])
            np.testing.assert_array_equal(acc.column(j, lo, hi), rows[lo:hi, j])
        np.testing.assert_array_equal(acc.array(), rows)


def test_dbc_states_the_scalings_the_tolerances_use():
    db, _ = load_dbc(load_channel_map("can_default"))
    sig = {s.name: s for m in db.messages for s in m.signals}
    assert sig["q1"].scale == 1e-6 and sig["pa1"].scale == 1 and sig["u1"].scale == 1e-3
    for s in sig.values():
        assert s.choices and "NaN" in [str(v) for v in s.choices.values()], s.name
        assert s.comment and "/bit" in s.comment


def test_dropout_round_trips_as_nan_and_values_within_half_lsb(tmp_path):
    log = make_log(n=60, extra=False)
    p = tmp_path / "bus.log"
    write_log(log, p)
    back = read_log(p)
    assert np.isnan(back.frame["q2"][7]) and not np.isnan(back.frame["q1"][7])
    tol = can_tolerance()
    for c in ("q1", "pa3", "u2"):
        assert np.nanmax(np.abs(back.frame[c] - log.frame[c])) <= tol[c]


def test_value_outside_the_dbc_range_is_a_write_error(tmp_path):
    from hydrolog.errors import LogWriteError

    log = make_log(n=5, extra=False, nan_at=None)
    log.frame.loc[2, "u1"] = 40.0         # beyond int16 mV
    with pytest.raises(LogWriteError, match=r"row 2 .*ValveCommand"):
        write_log(log, tmp_path / "x.log")
    assert not (tmp_path / "x.log").exists()


def test_extended_and_unknown_frames_are_reported(tmp_path):
    log = make_log(n=20, extra=False)
    p = tmp_path / "bus.log"
    write_log(log, p)
    text = p.read_text().splitlines()
    text.insert(3, "(0.010000) can0 12345678#DEADBEEF")
    text.insert(5, "(0.011000) can0 100#0102")                 # too short for JointAngles12
    p.write_text("\n".join(text) + "\n")
    back = read_log(p)
    issues = " | ".join(back.meta.issues)
    assert "0x12345678" in issues and "could not decode" in issues
    assert len(back) == 20
