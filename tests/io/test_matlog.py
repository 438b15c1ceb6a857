"""QUARC MAT and CSV files as QUARC writes them (scipy.io / numpy writers, not hydrolog's)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.io

from hydrolog.errors import LogReadError
from hydrolog.io import read_log

from .conftest import make_log


def _quarc_rows(log, deg_bar=False):
    cols = [c for c in log.frame.columns if c not in ("m_hat", "theta_m_t")]
    rows = log.frame[cols].to_numpy(float).T.copy()
    if deg_bar:
        for k, c in enumerate(cols):
            if c.startswith(("q", "qref")):
                rows[k] = np.degrees(rows[k])
            if c.startswith(("pa", "pb", "ps")):
                rows[k] = rows[k] / 1e5
    return cols, rows


@pytest.mark.parametrize("fmt", ["4", "5"])
def test_to_host_file_matrix(tmp_path, fmt):
    log = make_log()
    cols, rows = _quarc_rows(log)
    p = tmp_path / "run.mat"
    scipy.io.savemat(p, {"data": rows}, format=fmt)
    back = read_log(p)
    assert list(back.frame.columns) == cols
    for k, c in enumerate(cols):
        np.testing.assert_array_equal(back.frame[c].to_numpy(), rows[k], err_msg=c)


def test_degrees_and_bar_with_a_map(tmp_path):
    log = make_log()
    cols, rows = _quarc_rows(log, deg_bar=True)
    p = tmp_path / "lab.mat"
    scipy.io.savemat(p, {"rt_data": rows})          # another name: the only 2-D variable is used
    back = read_log(p, "quarc_deg_bar")
    np.testing.assert_allclose(back.block("q"), log.block("q"), rtol=1e-14, equal_nan=True)
    np.testing.assert_allclose(back.block("pa"), log.block("pa"), rtol=1e-14)


def test_time_down_the_first_column_is_transposed_and_said(tmp_path):
    log = make_log()
    cols, rows = _quarc_rows(log)
    p = tmp_path / "t.mat"
    scipy.io.savemat(p, {"data": rows.T})
    back = read_log(p)
    np.testing.assert_array_equal(back.frame["pb3"].to_numpy(), rows[cols.index("pb3")])
    assert any("transposed" in i for i in back.meta.issues)


def test_two_matrices_and_no_data_variable(tmp_path):
    p = tmp_path / "two.mat"
    scipy.io.savemat(p, {"a": np.ones((3, 5)), "b": np.ones((4, 5))})
    with pytest.raises(LogReadError, match=r"which variable.*a \(3x5\), b \(4x5\)"):
        read_log(p)


def test_too_few_rows_names_the_missing_angles(tmp_path):
    p = tmp_path / "short.mat"
    scipy.io.savemat(p, {"data": np.vstack([np.arange(5.0), np.ones((2, 5))])})
    with pytest.raises(LogReadError, match=r"missing channels q3-4 \(row 4, row 5\).*3 rows x 5 steps"):
        read_log(p)


def test_quarc_csv_with_and_without_header(tmp_path):
    log = make_log()
    cols, rows = _quarc_rows(log)
    p = tmp_path / "plain.csv"
    np.savetxt(p, rows.T, delimiter=",", fmt="%.17g")
    a = read_log(p)
    assert a.meta.format == "quarc-csv"
    np.testing.assert_array_equal(a.frame["pa2"].to_numpy(), rows[cols.index("pa2")])
    h = tmp_path / "named.csv"
    np.savetxt(h, rows.T, delimiter=",", fmt="%.17g", header=",".join(["time"] + cols[1:]), comments="")
    b = read_log(h)
    np.testing.assert_array_equal(b.frame["u4"].to_numpy(), rows[cols.index("u4")])
