"""hydrolog's CSV writer: byte for byte pandas' ``to_csv(float_format="%.17g")``, and every
float64 (subnormals, -0.0, nan, inf, 1e300) reads back equal."""

from __future__ import annotations

import numpy as np
import pandas as pd
from hypothesis import given, settings
from hypothesis import strategies as st

from hydrolog.io.csvlog import FLOAT_FORMAT, _ROWS, read_table, write_csv_table

AWKWARD = st.sampled_from([0.0, -0.0, np.nan, np.inf, -np.inf, 1e300, -1e300, 5e-324, -5e-324,
                           2.2250738585072014e-308, 2.225073858507201e-308, 0.1, 1 / 3, 1e16, 1e-5])
VALUES = st.one_of(st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True), AWKWARD)


@settings(max_examples=60, deadline=None)
@given(rows=st.integers(1, 12), cols=st.integers(1, 5), data=st.data())
def test_the_text_is_pandas_own_and_reads_back_exactly(tmp_path_factory, rows, cols, data):
    values = data.draw(st.lists(VALUES, min_size=rows * cols, max_size=rows * cols))
    frame = pd.DataFrame(np.array(values, float).reshape(rows, cols), columns=[f"c{i}" for i in range(cols)])
    d = tmp_path_factory.mktemp("csv")
    write_csv_table(frame, d / "ours.csv")
    frame.to_csv(d / "pandas.csv", index=False, float_format=FLOAT_FORMAT)
    assert (d / "ours.csv").read_bytes() == (d / "pandas.csv").read_bytes()
    back, warn = read_table(d / "ours.csv", "CSV log")
    assert not warn
    got = back.to_numpy(float)
    want = frame.to_numpy(float)
    # equal as numbers (pandas' reader gives "-0" back as 0.0, as it did before this writer)
    assert np.array_equal(got, want, equal_nan=True)


def test_long_tables_go_in_pieces(tmp_path):
    rng = np.random.default_rng(3)
    frame = pd.DataFrame(rng.normal(size=(2 * _ROWS + 5, 3)), columns=["t", "a", "b"])
    frame.iloc[_ROWS, 1] = np.nan
    write_csv_table(frame, tmp_path / "ours.csv")
    frame.to_csv(tmp_path / "pandas.csv", index=False, float_format=FLOAT_FORMAT)
    assert (tmp_path / "ours.csv").read_bytes() == (tmp_path / "pandas.csv").read_bytes()


def test_a_column_that_is_not_float_goes_to_pandas(tmp_path):
    frame = pd.DataFrame({"t": [0.0, 0.5], "n": [1, 2]})
    write_csv_table(frame, tmp_path / "ours.csv")
    assert (tmp_path / "ours.csv").read_text() == "t,n\n0,1\n0.5,2\n"
