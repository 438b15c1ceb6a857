"""Write-then-read round trips for every writer (hypothesis over random tables)."""

from __future__ import annotations

import shutil

import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hydrolog.io import Log, LogMeta, read_log, write_log
from hydrolog.io.convert import carried_columns
from hydrolog.io.registry import write_format

from .conftest import WRITE_TARGETS, make_log, same_table


@pytest.mark.parametrize("name,fmt,exact", WRITE_TARGETS)
def test_round_trip_keeps_table_and_meta(tmp_path, small_log, name, fmt, exact):
    path = tmp_path / name
    write_log(small_log, path, format=fmt)
    back = read_log(path)
    cols = carried_columns(small_log.frame.columns, write_format(path, fmt))
    same_table(small_log, back, exact=exact, cols=cols)
    assert back.meta.rig == "lab4dof"
    assert back.meta.extra["events"] == small_log.meta.extra["events"]
    if exact:
        assert back.meta.start_time == small_log.meta.start_time
    else:
        assert abs(back.meta.start_time - small_log.meta.start_time) < 1e-6
    assert any("q2: 1 NaN" in i for i in back.meta.issues)


@pytest.mark.parametrize("name,fmt,exact", WRITE_TARGETS)
def test_overwrite_replaces_the_old_file(tmp_path, name, fmt, exact):
    path = tmp_path / name
    write_log(make_log(n=50, seed=1), path, format=fmt)
    write_log(make_log(n=80, seed=2), path, format=fmt)
    assert len(read_log(path)) == 80
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]
    assert leftovers == []


finite = st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False)


@st.composite
def tables(draw):
    n = draw(st.integers(2, 30))
    steps = draw(st.lists(st.floats(1e-3, 0.1), min_size=n - 1, max_size=n - 1))
    t = np.concatenate([[draw(st.floats(0, 10))], np.zeros(n - 1)])
    t[1:] = t[0] + np.cumsum(steps)
    t = np.unique(t)
    n = len(t)
    d = {"t": t}
    for c in ["q1", "q2", "q3", "q4"]:
        d[c] = np.array(draw(st.lists(st.floats(-3, 3, allow_nan=False), min_size=n, max_size=n)))
    for c in ["pa1", "pa2", "pa3", "pa4", "pb1", "pb2", "pb3", "pb4"]:
        d[c] = np.array(draw(st.lists(st.floats(0, 3e7, allow_nan=False), min_size=n, max_size=n)))
    if draw(st.booleans()):
        d["m_true"] = np.array(draw(st.lists(st.floats(0, 20), min_size=n, max_size=n)))
    if draw(st.booleans()):
        d["m_hat"] = np.array(draw(st.lists(finite, min_size=n, max_size=n)))
    if draw(st.booleans()):
        k = draw(st.integers(0, n - 1))
        d["pa1"][k] = np.nan
    return Log(pd.DataFrame(d), LogMeta(start_time=draw(st.one_of(st.none(), st.floats(0, 2e9)))))


EXACT = [(n, f) for n, f, e in WRITE_TARGETS if e]


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(log=tables())
@pytest.mark.parametrize("name,fmt", EXACT)
def test_exact_writers_round_trip_any_table(tmp_path, log, name, fmt):
    path = tmp_path / name
    if path.is_dir():
        shutil.rmtree(path)
    write_log(log, path, format=fmt)
    back = read_log(path)
    # t comes back exactly (from the float64 copy in MCAP / bags, as stored in CSV / MAT)
    same_table(log, back, exact=True)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(log=tables())
@pytest.mark.parametrize("suffix", [".log", ".asc", ".blf", ".trc"])
def test_can_writers_round_trip_within_dbc_scaling(tmp_path, log, suffix):
    path = tmp_path / f"x{suffix}"
    write_log(log, path)
    back = read_log(path)
    cols = carried_columns(log.frame.columns, write_format(path))
    t0 = log.t[0]
    shifted = Log(log.frame.assign(t=log.frame["t"] - t0), log.meta)
    same_table(shifted, back, exact=False, cols=cols)


def test_mcap_is_readable_by_the_mcap_library_alone(tmp_path):
    """Joint states at the log's rate, the pressure topics, the payload truth by name, the meta."""
    import json

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    log = make_log(n=81)
    p = tmp_path / "a.mcap"
    write_log(log, p)
    stamps, masses, topics = [], [], set()
    with open(p, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, ch, msg, dec in r.iter_decoded_messages():
            topics.add(ch.topic)
            if ch.topic == "/joint_states":
                stamps.append(msg.log_time)
                assert list(dec.name) == ["j1", "j2", "j3", "j4"]
            if ch.topic == "/hydrolog/payload/true_mass":
                masses.append(dec.data)
        meta = {m.name: m.metadata for m in r.iter_metadata()}
    rate = 1e9 / np.median(np.diff(stamps))
    np.testing.assert_allclose(rate, 1 / 0.025, rtol=1e-9)
    assert {f"/hydraulics/j{i}/pressure_{s}" for i in range(1, 5) for s in "ab"} <= topics
    np.testing.assert_array_equal(masses, log.frame["m_true"].to_numpy())
    assert json.loads(meta["hydrolog"]["meta"])["rig"] == "lab4dof"
