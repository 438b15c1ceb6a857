"""ROS 2 sqlite3 rows in batches (hydrolog.io.bag2rows) against rosbags, on every ROS 2 bag.

- the storage opened without the message count lists what rosbags' lists;
- each topic's batches are the messages, times and bytes rosbags' ``AnyReader.messages`` gives;
- the whole read equals the read through rosbags' own iteration; bags whose order the rows
  cannot give (equal or decreasing timestamps on a topic) go through rosbags; MCAP storage is
  not taken for rows.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from hydrolog.io import write_log
from hydrolog.io.bag1chunks import NotBulk
from hydrolog.io.bag2rows import directory_reader, sqlite_batches
from hydrolog.io.bags import _reader

from .conftest import make_log
from .test_bag1chunks import check_read
from .test_roscolumns import FIXTURES, _varied_bags


def _rewrite(src: Path, dst: Path, *, storage="sqlite3", tie=None, back=None) -> Path:
    """``src`` written again by rosbags' Writer; every 9th message of topic ``tie`` at the time
    of the one before, of topic ``back`` 1 ms before it."""
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import StoragePlugin, Writer

    plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}[storage]
    with _reader(src) as r, Writer(dst, version=9, storage_plugin=plugin) as w:
        assert isinstance(r, AnyReader)
        conns = {c.id: w.add_connection(c.topic, c.msgtype, typestore=r.typestore) for c in r.connections}
        prev = {}
        for k, (c, t, raw) in enumerate(r.messages()):
            if c.topic in (tie, back) and k % 9 == 0 and c.id in prev:
                t = prev[c.id] if c.topic == tie else prev[c.id] - 1_000_000
            prev[c.id] = t
            w.write(conns[c.id], t, raw)
    return dst


def _older_schema(src: Path, dst: Path) -> Path:
    """``src`` copied without its ``schema`` table: rosbags reads it as schema 2 (no message
    definitions in the file), which the count-free storage leaves to rosbags' own ``_open``."""
    import shutil
    import sqlite3

    shutil.copytree(src, dst)
    db = next(dst.glob("*.db3"))
    with sqlite3.connect(db) as con:
        con.execute("DROP TABLE schema")
    return dst


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    d = tmp_path_factory.mktemp("bag2")
    write_log(make_log(n=300), d / "h", format="ros2-sqlite3")
    out = {"hydrolog": d / "h", "db3": next((d / "h").glob("*.db3")), "varied": _varied_bags(d)[1]}
    out["tie"] = _rewrite(d / "h", d / "tie", tie="/joint_states")
    out["back"] = _rewrite(d / "h", d / "back", back="/hydraulics/j2/pressure_a")
    out["mcap storage"] = _rewrite(d / "h", d / "mcap", storage="mcap")
    out["schema 2"] = _older_schema(d / "h", d / "old")
    if (FIXTURES / "ros2-rosbag2" / "talker_sqlite3").is_dir():
        out["talker"] = FIXTURES / "ros2-rosbag2" / "talker_sqlite3"
    return out


def _any(path: Path, fast: bool):
    r = _reader(path)
    if fast and path.is_dir():
        r.readers = [directory_reader(path)]
    return r


def test_storage_without_counts_lists_what_rosbags_lists(bags):
    for name, path in bags.items():
        if name == "mcap storage":
            continue
        with _any(path, False) as lib, _any(path, True) as ours:
            if path.is_dir():
                ours_storage = ours.readers[0].storage.storages
                assert [[c[:5] + c[6:7] for c in s.connections] for s in ours_storage] == \
                    [[c[:5] + c[6:7] for c in s.connections] for s in lib.readers[0].storage.storages], name
            assert [c[:7] for c in ours.connections] == [c[:7] for c in lib.connections], name   # not the owner
            assert {k: v[:3] for k, v in ours.topics.items()} == {k: v[:3] for k, v in lib.topics.items()}, name
            assert ours.typestore.fielddefs == lib.typestore.fielddefs, name
            assert (ours.start_time, ours.end_time, ours.message_count) == \
                (lib.start_time, lib.end_time, lib.message_count), name


def test_batches_give_rosbags_messages_on_every_sqlite3_bag(bags):
    seen = 0
    for name in ("hydrolog", "db3", "varied", "talker", "schema 2"):
        if name not in bags:
            continue
        path = bags[name]
        with _any(path, False) as lib:
            want = {c.topic: [(t, bytes(raw)) for _, t, raw in lib.messages(connections=[c])]
                    for c in lib.connections}
        with _any(path, True) as r:
            got: dict[str, list] = {}
            for conn, times, data in sqlite_batches(r.readers[0], r.connections):
                assert len(times) == len(data)
                got.setdefault(conn.topic, []).extend(zip(times.tolist(), data))
        assert got == {k: v for k, v in want.items() if v}, name
        seen += sum(map(len, got.values()))
    assert seen > 3000


@pytest.mark.parametrize("name", ["hydrolog", "db3", "varied", "tie", "back", "mcap storage", "schema 2"])
def test_read_equals_rosbags_iteration_and_falls_back(bags, name):
    check_read(bags[name], refused=name in ("tie", "back"))
    if name == "mcap storage":        # not rows: hydrolog.io.bag2mcap's (tests/io/test_bag2mcap.py)
        with _any(bags[name], True) as r, pytest.raises(NotBulk):
            list(sqlite_batches(r.readers[0], r.connections))
