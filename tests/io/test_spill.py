"""The spill file of a live record (hydrolog/io/spill.py): rows written as they come read back
exactly, a row cut short is left out with a warning, a damaged file is one error naming it,
and the log written from a spill is, byte for byte, the log written from the same rows in memory."""

import numpy as np
import pytest
from click.testing import CliRunner

from hydrolog.cli.main import cli
from hydrolog.errors import LogReadError
from hydrolog.io import read_log, write_log
from hydrolog.io.log import Log, LogMeta
from hydrolog.io import spill as spill_mod
from hydrolog.io.spill import Spill, read_spill, record_frame, spill_info, spill_path_for
from hydrolog.live.record import write_spill_log
from hydrolog.trace import TraceRecorder

COLUMNS = ("t", "q1", "q2", "usent1", "usent2", "m_hat", "loop_ms")
HEADER = {"rig": "lab4dof", "period": 0.025, "start_time": 1.7e9, "meta": {"bus": "virtual", "dbc": "x.dbc"}}


def _rows(n, seed=0):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n, len(COLUMNS)))
    a[:, 0] = np.arange(n) * 0.025
    a[:, 3:5] = np.nan          # a column with no value at all is left out of the log
    a[::7, 5] = np.nan          # NaN cells stay NaN
    a[3, 1] = -0.0
    return a


def test_rows_appended_in_pieces_read_back_exactly(tmp_path):
    a = _rows(50)
    sp = Spill(tmp_path / "r.spill", COLUMNS, HEADER, sync_s=0.01)
    for lo, hi in ((0, 1), (1, 17), (17, 17), (17, 50)):
        sp.append(a[lo:hi])
    sp.close()
    info, table = read_spill(tmp_path / "r.spill")
    assert info.columns == COLUMNS and info.rows == 50 and not info.warnings
    assert info.header["rig"] == "lab4dof" and info.header["meta"]["bus"] == "virtual"
    assert table.tobytes() == a.tobytes()  # bit for bit, -0.0 and NaN included
    blocks = list(spill_mod.iter_spill(info, rows=7))
    assert [len(b) for b in blocks] == [7] * 7 + [1]
    np.testing.assert_array_equal(np.vstack(blocks), a)


def test_a_row_cut_short_is_left_out_with_a_warning(tmp_path):
    p = tmp_path / "cut.spill"
    sp = Spill(p, COLUMNS, HEADER, sync_s=None)
    sp.append(_rows(5))
    sp.close()
    with open(p, "ab") as f:
        f.write(b"\0" * 20)  # a kill in the middle of a row
    log = read_log(p)
    assert len(log) == 5 and "cut short (20 of 56 bytes" in log.meta.warnings[0]
    assert log.meta.extra["live"]["recovered"] and log.meta.rig == "lab4dof" and log.meta.start_time == 1.7e9
    assert "usent1" not in log.frame.columns


@pytest.mark.parametrize("content, why", [
    (b"", "not a hydrolog live spill"),
    (b"t,q1\n0,1\n", "not a hydrolog live spill"),
    (spill_mod.MAGIC + b"{not json\n", "damaged spill header"),
    (spill_mod.MAGIC + b'{"columns": ["t"], "dtype": ">i4"}\n', "damaged spill header"),
    (spill_mod.MAGIC + b'{"dtype": "<f8"}\n', "damaged spill header"),
])
def test_a_damaged_spill_is_one_error_naming_it(tmp_path, content, why):
    p = tmp_path / "bad.spill"
    p.write_bytes(content)
    with pytest.raises(LogReadError, match=f"{p}: {why}"):
        spill_info(p)
    res = CliRunner().invoke(cli, ["convert", str(p), "-o", str(tmp_path / "out.csv")])
    assert res.exit_code == 1
    assert res.stderr.strip().splitlines() == [res.stderr.strip()] and res.stderr.startswith(f"Error: {p}: {why}")
    assert not (tmp_path / "out.csv").exists()


@pytest.mark.parametrize("suffix", [".csv", ".mcap"])
def test_the_log_from_a_spill_is_the_log_from_memory_byte_for_byte(tmp_path, monkeypatch, suffix):
    monkeypatch.setattr(spill_mod, "BLOCK_ROWS", 9)  # many blocks: written in pieces (MCAP: events between them)
    a = _rows(40)
    sp = Spill(tmp_path / "r.spill", COLUMNS, HEADER, sync_s=None)
    sp.append(a)
    sp.close()
    meta = LogMeta(start_time=1.7e9, source="live", format="live", rig="lab4dof", sample_period=0.025,
                   extra={"kind": "live", "events": [{"t": t, "kind": "load_change"} for t in (0.5, 0.1, 0.225, 5.0)]})
    m_true = np.linspace(0, 5, 40)
    frame = record_frame(a, COLUMNS)
    frame["m_true"] = m_true
    write_log(Log(frame, meta), tmp_path / f"memory{suffix}")
    write_spill_log(spill_info(tmp_path / "r.spill"), tmp_path / f"spill{suffix}", meta, {"m_true": m_true})
    assert (tmp_path / f"spill{suffix}").read_bytes() == (tmp_path / f"memory{suffix}").read_bytes()
    if suffix == ".csv":
        assert (tmp_path / "spill.meta.json").read_bytes() == (tmp_path / "memory.meta.json").read_bytes()
    assert not list(tmp_path.glob(".*"))  # written through atomic_file: no temporary left


def test_a_spilling_recorder_gives_every_row_as_the_memory_one_keeps_it(tmp_path):
    """Chunks of 5 rows, a write every 3: rows finished (the next one made) go to the spill,
    a row still open takes late writes (the command an observer hears after the sample)."""
    mem = TraceRecorder(("t", "q", "u"), 2, chunk=5)
    rec = TraceRecorder(("t", "q", "u"), 2, chunk=5)
    sp = Spill(tmp_path / "r.spill", rec.columns, HEADER, sync_s=None)
    rec.spill_to(sp, every=3)
    for k in range(23):
        for r in (mem, rec):
            row = r.new_row()
            r.put(row, "t", k * 0.025)
            r.put(row, "q", [k, -k])
            if k % 4:
                r.put(r.last_row(), "u", [0.5 * k, 1.0])
        assert len(rec) == len(mem) == k + 1
        assert sp.rows >= k + 1 - 5  # never more than a chunk behind
    for r in (mem, rec):
        r.put(r.last_row(), "u", [9.0, 9.0])
    rec.flush()
    sp.close()
    assert read_spill(sp.path)[1].tobytes() == mem.table().tobytes()
    with pytest.raises(ValueError, match="keeps no table"):
        rec.table()


def test_spill_paths_are_fresh_beside_the_output(tmp_path):
    a, b = spill_path_for(tmp_path / "run.csv"), spill_path_for(tmp_path / "run.csv")
    assert a != b and a.parent == tmp_path and a.name.startswith("run.csv.") and a.suffix == ".spill"
    assert a.exists() and a.stat().st_size == 0  # taken: no other run gets the same name
