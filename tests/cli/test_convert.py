"""``hydrolog convert``: between all formats with writers; what cannot be carried is said."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from hydrolog.cli.main import cli
from hydrolog.io import read_log, write_log
import hydrolog_tests_io_helpers as _h  # tests/io/conftest.py, loaded by tests/cli/conftest.py

WRITE_TARGETS = _h.WRITE_TARGETS
make_log = _h.make_log
same_table = _h.same_table


def _run(*args):
    return CliRunner().invoke(cli, ["convert", *map(str, args)])


@pytest.mark.parametrize("name,fmt,exact", WRITE_TARGETS)
def test_convert_from_mcap_to_every_format(tmp_path, name, fmt, exact):
    log = make_log(n=50)
    src = tmp_path / "src.mcap"
    write_log(log, src)
    dst = tmp_path / name
    args = [src, "-o", dst] + (["--format", fmt] if fmt else [])
    out = _run(*args)
    assert out.exit_code == 0, out.output
    assert out.output.startswith(f"wrote {dst}")
    back = read_log(dst)
    if exact:
        same_table(log, back)
    else:
        assert "not carried by" in out.output and "m_hat" in out.output
        same_table(log, back, exact=False, cols=[c for c in log.frame.columns
                                                 if c not in ("m_hat", "theta_m_t")])


def test_convert_chain_stays_exact(tmp_path):
    log = make_log(n=30)
    p = tmp_path / "a.csv"
    write_log(log, p)
    for nxt in ("b.bag", "c_ros2", "d.mat", "e.mcap", "f.csv"):
        out = _run(p, "-o", tmp_path / nxt)
        assert out.exit_code == 0, out.output
        p = tmp_path / nxt
    same_table(log, read_log(p))
    assert read_log(p).meta.rig == "lab4dof"


def test_convert_json_and_errors(tmp_path):
    src = tmp_path / "a.csv"
    write_log(make_log(n=20), src)
    out = _run("--json", src, "-o", tmp_path / "b.log")
    assert out.exit_code == 0
    d = json.loads(out.output)
    assert d["format"] == "candump" and d["rows"] == 20 and "m_hat" in d["dropped"]
    assert "m_true" in d["columns"] and "m_true" not in d["dropped"]
    bad = _run(src, "-o", tmp_path / "b.xyz")
    assert bad.exit_code == 1 and bad.output.startswith("Error: ") and ".xyz" in bad.output
    nodir = _run(src, "-o", tmp_path / "no" / "b.mcap")
    assert nodir.exit_code == 1 and "does not exist" in nodir.output
    usage = _run(src)
    assert usage.exit_code == 2


def test_convert_result_to_frame(tmp_path):
    from hydrolog.io.convert import convert_log

    src = tmp_path / "a.csv"
    log = make_log(n=10)
    write_log(log, src)
    res = convert_log(src, tmp_path / "b.trc")
    tab = res.to_frame()
    assert list(tab.column) == list(res.columns) + list(res.dropped)
    assert set(tab.column) == set(log.frame.columns)
    assert set(tab[~tab.carried].column) == {"m_hat", "theta_m_t"}
