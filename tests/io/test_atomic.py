"""Write-then-rename: a failed write leaves the old file and no temporary file behind."""

import pytest

from hydrolog.errors import LogWriteError
from hydrolog.io.atomic import atomic_file


def test_clean_block_renames_over_the_target(tmp_path):
    p = tmp_path / "x.csv"
    p.write_text("old")
    with atomic_file(p) as tmp:
        assert tmp != p and tmp.parent == p.parent
        tmp.write_text("new")
        assert p.read_text() == "old"  # nothing under the final name until the end
    assert p.read_text() == "new"
    assert [f.name for f in tmp_path.iterdir()] == ["x.csv"]


def test_failure_keeps_the_old_file_and_removes_the_temporary(tmp_path):
    p = tmp_path / "x.log"
    p.write_text("old")
    with pytest.raises(ValueError, match="boom"):
        with atomic_file(p, keep_suffix=True) as tmp:
            assert tmp.suffix == ".log"
            tmp.write_text("half")
            raise ValueError("boom")
    assert p.read_text() == "old"
    assert [f.name for f in tmp_path.iterdir()] == ["x.log"]


def test_os_error_names_the_target(tmp_path):
    p = tmp_path / "missing_dir" / "x.mcap"
    with pytest.raises(LogWriteError, match=r"x\.mcap"):
        with atomic_file(p) as tmp:
            tmp.write_bytes(b"data")


def test_a_sidecar_pair_fails_together(tmp_path):
    p, m = tmp_path / "x.csv", tmp_path / "x.meta.json"
    with pytest.raises(RuntimeError):
        with atomic_file(p) as a, atomic_file(m) as b:
            a.write_text("table")
            b.write_text("meta")
            raise RuntimeError
    assert list(tmp_path.iterdir()) == []
