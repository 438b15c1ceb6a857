"""Write-then-rename: a failed write leaves the old file and no temporary file behind."""

import pytest

from hydrolog.errors import LogWriteError
from hydrolog.io.atomic import atomic_file, atomic_folder, write_text_atomic


def test_clean_block_renames_over_the_target(tmp_path):
    p = tmp_path / "x.csv"
    p.write_text("old")
    with atomic_file(p) as tmp:
        assert tmp != p and tmp.name == p.name and tmp.parent.parent == p.parent
        tmp.write_text("new")
        assert p.read_text() == "old"  # nothing under the final name until the end
    assert p.read_text() == "new"
    assert [f.name for f in tmp_path.iterdir()] == ["x.csv"]


def test_failure_keeps_the_old_file_and_removes_the_temporary(tmp_path):
    p = tmp_path / "x.log"
    p.write_text("old")
    with pytest.raises(ValueError, match="boom"):
        with atomic_file(p) as tmp:
            assert tmp.suffix == ".log"  # python-can picks the format from it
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


def test_missing_or_file_folder_is_refused_naming_it(tmp_path):
    with pytest.raises(LogWriteError, match="does not exist"):
        write_text_atomic(tmp_path / "nope" / "x.toml", "a")
    (tmp_path / "f").write_text("a file")
    with pytest.raises(LogWriteError, match="is not a folder"):
        write_text_atomic(tmp_path / "f" / "x.toml", "a")


def test_a_folder_is_not_replaced_by_a_file(tmp_path):
    (tmp_path / "x.csv").mkdir()
    with pytest.raises(LogWriteError, match="is a folder"):
        write_text_atomic(tmp_path / "x.csv", "a")
    assert (tmp_path / "x.csv").is_dir()
    assert [f.name for f in tmp_path.iterdir()] == ["x.csv"]


def test_written_file_has_the_usual_mode(tmp_path):
    import os

    umask = os.umask(0)
    os.umask(umask)
    write_text_atomic(tmp_path / "x.json", "{}")
    assert (tmp_path / "x.json").stat().st_mode & 0o777 == 0o666 & ~umask


def test_folder_replaces_only_what_it_may(tmp_path):
    bag = tmp_path / "run"
    with atomic_folder(bag) as tmp:
        tmp.mkdir()
        (tmp / "a").write_text("1")
    assert (bag / "a").read_text() == "1"
    with pytest.raises(LogWriteError, match="not a ROS 2 bag"):
        with atomic_folder(bag, what="ROS 2 bag") as tmp:
            tmp.mkdir()
    assert (bag / "a").read_text() == "1"
    with atomic_folder(bag, replaceable=lambda p: (p / "a").is_file()) as tmp:
        tmp.mkdir()
        (tmp / "b").write_text("2")
    assert sorted(f.name for f in bag.iterdir()) == ["b"]
    assert [f.name for f in tmp_path.iterdir()] == ["run"]


def test_a_writer_that_writes_nothing_is_an_error(tmp_path):
    with pytest.raises(LogWriteError, match="wrote nothing"):
        with atomic_file(tmp_path / "x.csv"):
            pass
    assert list(tmp_path.iterdir()) == []


def test_writers_side_by_side_in_one_folder(tmp_path):
    """Each writer syncs its own file and the folder, never its neighbours' temporaries."""
    from concurrent.futures import ThreadPoolExecutor

    def write(k):
        for i in range(15):
            write_text_atomic(tmp_path / f"w{k}_{i}.txt", "x" * 1000)

    with ThreadPoolExecutor(4) as pool:
        list(pool.map(write, range(4)))
    assert len(list(tmp_path.iterdir())) == 60
