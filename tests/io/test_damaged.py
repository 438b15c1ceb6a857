"""Damaged files read as far as they are whole (docs/reading.md).

- an MCAP cut short (no summary or footer, as after a power loss) gives the messages of its
  complete chunks, with a warning saying up to when; a complete chunk that fails its CRC is
  still an error;
- a ROS 1 bag cut short: rosbags reads only indexed bags, so it is an error that says so and
  what to do;
- a CSV row with a value that is not a number, or a line with more fields than the header, is
  skipped and named by its line number; a column of text is still an error.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from hydrolog.cli.main import cli
from hydrolog.errors import LogReadError
from hydrolog.io import read_log, write_log

from .conftest import make_log

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"


@pytest.fixture(scope="module")
def mcaps(tmp_path_factory):
    d = tmp_path_factory.mktemp("mcaps")
    write_log(make_log(n=6000, nan_at=None), d / "long.mcap")
    return [d / "long.mcap", SAMPLES / "load_steps.mcap", SAMPLES / "p2p_empty.mcap"]


def _chunk_ends(path: Path) -> list[int]:
    """Byte offsets where each chunk record of the file ends (read with the mcap library)."""
    from mcap.records import Chunk, DataEnd
    from mcap.stream_reader import StreamReader

    ends = []
    with open(path, "rb") as f:
        for rec in StreamReader(f, emit_chunks=True).records:
            if isinstance(rec, (Chunk, DataEnd)):
                ends.append((type(rec).__name__, f.tell()))
    return [pos for kind, pos in ends if kind == "Chunk"]


@pytest.mark.parametrize("frac", [0.35, 0.7, 0.97])
def test_mcap_cut_short_reads_its_complete_chunks(tmp_path, mcaps, frac):
    for src in mcaps:
        data = src.read_bytes()
        ends = _chunk_ends(src)
        assert len(ends) >= 2, src
        cut = max(int(frac * ends[-1]), ends[0] + 1)
        p = tmp_path / src.name
        p.write_bytes(data[:cut])
        full = read_log(src)
        log = read_log(p)
        assert 0 < len(log) < len(full), src
        (w,) = log.meta.warnings
        assert str(p) in w and "cut short" in w and "power loss" in w
        whole = sum(e <= cut for e in ends)
        assert f"read its {whole} complete chunk(s)" in w
        # what it gives is the start of the full log, value for value
        n = len(log) - 1     # the last row may lack a pressure its chunk-mate carried
        np.testing.assert_allclose(log.frame["t"].to_numpy()[:n], full.frame["t"].to_numpy()[:n], rtol=0, atol=1e-9)
        for c in ("q1", "q4", "pa2", "pb3"):
            np.testing.assert_array_equal(log.frame[c].to_numpy()[:n], full.frame[c].to_numpy()[:n], err_msg=c)
        t_end = float(w.split(" s after the first")[0].rsplit(" ", 1)[1])
        assert log.duration <= t_end + 0.1


def test_mcap_cut_before_its_first_chunk_ends_is_an_error(tmp_path, mcaps):
    for src in mcaps:
        ends = _chunk_ends(src)
        p = tmp_path / src.name
        p.write_bytes(src.read_bytes()[:ends[0] - 10])
        with pytest.raises(LogReadError, match="before the end of its first chunk"):
            read_log(p)


def test_mcap_cut_after_its_data_keeps_every_message_without_a_warning(tmp_path, mcaps):
    for src in mcaps[:2]:
        p = tmp_path / src.name
        p.write_bytes(src.read_bytes()[:-30])       # the footer and the end of the summary gone
        log = read_log(p)
        assert len(log) == len(read_log(src)) and not log.meta.warnings
        assert any("summary" in i for i in log.meta.issues)


def test_mcap_cut_with_a_damaged_complete_chunk_is_still_an_error(tmp_path, mcaps):
    src = mcaps[0]
    ends = _chunk_ends(src)
    data = bytearray(src.read_bytes()[: (ends[1] + ends[2]) // 2])
    data[ends[0] - 100] ^= 0xFF                   # inside the first (complete) chunk
    p = tmp_path / "bad.mcap"
    p.write_bytes(bytes(data))
    with pytest.raises(LogReadError, match=str(p)):
        read_log(p)


def test_convert_of_a_cut_mcap_prints_the_warning(tmp_path, mcaps):
    src = mcaps[1]
    p = tmp_path / "cut.mcap"
    p.write_bytes(src.read_bytes()[: _chunk_ends(src)[-1] - 5])
    r = CliRunner().invoke(cli, ["convert", str(p), "-o", str(tmp_path / "out.csv")])
    assert r.exit_code == 0, r.output
    assert "Warning: " in r.output and "cut short" in r.output
    assert "Traceback" not in r.output


@pytest.mark.parametrize("frac", [0.3, 0.9])
def test_ros1_bag_cut_short_says_why_and_what_to_do(tmp_path, frac):
    for n in (300, 2000):
        src = tmp_path / f"whole{n}.bag"
        write_log(make_log(n=n), src)
        data = src.read_bytes()
        p = tmp_path / f"cut{n}.bag"
        p.write_bytes(data[: int(frac * len(data))])
        with pytest.raises(LogReadError, match="index") as err:
            read_log(p)
        assert str(p) in str(err.value) and "rosbag reindex" in str(err.value)


# ---------------------------------------------------------------- CSV rows
def _csv_with_garbage(tmp_path, name, garbage_rows):
    log = make_log(n=60, nan_at=None)
    p = tmp_path / name
    write_log(log, p)
    lines = p.read_text().splitlines()
    for k, text in garbage_rows:        # k: 0-based data row
        cells = lines[1 + k].split(",")
        cells[2] = text
        lines[1 + k] = ",".join(cells)
    p.write_text("\n".join(lines) + "\n")
    return log, p


@pytest.mark.parametrize("rows", [[(10, "abc")], [(0, "1.2.3"), (33, "#REF!")], [(59, "--")]])
def test_csv_row_with_text_is_skipped_and_named_by_line(tmp_path, rows):
    log, p = _csv_with_garbage(tmp_path, "g.csv", rows)
    got = read_log(p)
    assert len(got) == len(log) - len(rows)
    (w,) = got.meta.warnings
    assert f"{len(rows)} row(s) with a value that is not a number skipped" in w
    assert "line " + ", ".join(str(k + 2) for k, _ in rows) in w
    keep = np.setdiff1d(np.arange(len(log)), [k for k, _ in rows])
    np.testing.assert_array_equal(got.frame["q1"].to_numpy(), log.frame["q1"].to_numpy()[keep])


def test_quarc_csv_row_with_text_is_skipped(tmp_path):
    t = np.arange(50) * 0.001
    rows = np.column_stack([t] + [np.sin(t * (i + 1)) for i in range(16)])
    text = [",".join(f"{v:.9g}" for v in r) for r in rows]
    text[7] = text[7].replace(text[7].split(",")[3], "NaN?", 1)
    for header in (False, True):
        p = tmp_path / f"quarc_{header}.csv"
        p.write_text(("time," + ",".join(f"s{i}" for i in range(16)) + "\n" if header else "")
                     + "\n".join(text) + "\n")
        got = read_log(p)
        assert len(got) == 49
        assert f"line {8 + header}" in got.meta.warnings[0]


def test_csv_line_with_extra_fields_is_skipped_and_named(tmp_path):
    log = make_log(n=40, nan_at=None)
    p = tmp_path / "x.csv"
    write_log(log, p)
    lines = p.read_text().splitlines()
    lines[6] += ",1,2"
    p.write_text("\n".join(lines) + "\n")
    got = read_log(p)
    assert len(got) == 39
    assert any("more fields than the header" in w and "line 7" in w for w in got.meta.warnings)


def test_csv_column_of_text_is_still_an_error(tmp_path):
    p = tmp_path / "notes.csv"
    p.write_text("t,q1,note\n0,1,start\n0.1,1,moving\n0.2,1,stop\n")
    with pytest.raises(LogReadError, match="non-numeric column.*note"):
        read_log(p)


def test_estimate_on_a_cut_mcap_is_doubtful_and_says_why(tmp_path):
    src = SAMPLES / "load_steps.mcap"
    p = tmp_path / "cut.mcap"
    p.write_bytes(src.read_bytes()[: _chunk_ends(src)[-1] - 5])
    r = CliRunner().invoke(cli, ["estimate", str(p), "--json"])
    assert r.exit_code == 0, r.output
    import json

    d = json.loads(r.stdout)
    assert d["verdict"] != "ok" and any("cut short" in w for w in d["warnings"])
