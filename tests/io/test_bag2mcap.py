"""ROS 2 bags in MCAP storage through the bare-MCAP walk (hydrolog.io.bag2mcap) against rosbags.

- each topic's messages, log times and bytes are what rosbags' ``AnyReader.messages`` gives, on
  the recorded fixtures and on bags written here;
- the whole read equals the read through rosbags' own iteration; bags whose order the walk
  cannot give (equal or decreasing log times on a topic) and sqlite3 storage go through rosbags.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from hydrolog.io import write_log
from hydrolog.io.bag1chunks import NotBulk
from hydrolog.io.bag2mcap import feed_mcap_storage, mcap_storage
from hydrolog.io.bag2rows import directory_reader
from hydrolog.io.bags import _reader

from .conftest import make_log
from .test_bag1chunks import check_read
from .test_bag2rows import _rewrite
from .test_roscolumns import FIXTURES, _varied_bags


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    d = tmp_path_factory.mktemp("bag2mcap")
    write_log(make_log(n=300), d / "h", format="ros2-mcap")
    out = {"hydrolog": d / "h", "varied": _rewrite(_varied_bags(d)[1], d / "varied_mcap", storage="mcap")}
    out["tie"] = _rewrite(d / "h", d / "tie", storage="mcap", tie="/joint_states")
    out["back"] = _rewrite(d / "h", d / "back", storage="mcap", back="/hydraulics/j2/pressure_a")
    out["sqlite3 storage"] = _rewrite(d / "h", d / "sq", storage="sqlite3")
    for name in ("talker_mcap", "cdr_test_mcap"):
        if (FIXTURES / "ros2-rosbag2" / name).is_dir():
            out[name] = FIXTURES / "ros2-rosbag2" / name
    return out


class _Collect:
    def __init__(self):
        self.msgs = []

    def add(self, stamp, raw):
        self.msgs.append((int(stamp), bytes(raw)))

    def add_block(self, stamps, block):
        self.msgs += [(int(t), row.tobytes()) for t, row in zip(stamps, block)]


def test_walk_gives_rosbags_messages_on_every_mcap_storage_bag(bags):
    seen = 0
    for name in ("hydrolog", "varied", "talker_mcap", "cdr_test_mcap"):
        if name not in bags:
            continue
        path = bags[name]
        lib = _reader(path)
        with lib:
            want = {c.topic: [(t, bytes(raw)) for _, t, raw in lib.messages(connections=[c])]
                    for c in lib.connections}
        r = _reader(path)
        r.readers = [directory_reader(path)]
        got: dict[str, _Collect] = {}
        with r:
            assert mcap_storage(r.readers[0])
            feed_mcap_storage(r.readers[0], r.connections, lambda c: got.setdefault(c.topic, _Collect()))
        assert {k: v.msgs for k, v in got.items() if v.msgs} == {k: v for k, v in want.items() if v}, name
        seen += sum(len(v) for v in want.values())
    assert seen > 2000


@pytest.mark.parametrize("name", ["hydrolog", "varied", "tie", "back", "sqlite3 storage"])
def test_read_equals_rosbags_iteration_and_falls_back(bags, name):
    check_read(bags[name], refused=name in ("tie", "back"))


def test_sqlite3_storage_is_not_taken_for_mcap(bags):
    r = _reader(bags["sqlite3 storage"])
    r.readers = [directory_reader(bags["sqlite3 storage"])]
    with r:
        assert not mcap_storage(r.readers[0])
        with pytest.raises(NotBulk):
            feed_mcap_storage(r.readers[0], r.connections, lambda c: None)
