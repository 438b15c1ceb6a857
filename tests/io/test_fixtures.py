"""Every real recorded file in ../shared/fixtures opens in inspect, listing its topics and counts
(checked against the container library's own figures), and fails estimation-style reading with
one message naming the channels it needs and the topics it has."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from hydrolog.cli.main import COMMANDS, cli
from hydrolog.io import read_log
from hydrolog.io.inspect import inspect_log
from hydrolog.io.log import MissingChannelsError

FIXTURES = ["evo/tf_example.bag", "ros2-rosbag2/talker_mcap", "ros2-rosbag2/talker_sqlite3",
            "ros2-rosbag2/cdr_test_mcap", "ros2-rosbag2/empty_bag", "ros2-rosbag2/only_topics.mcap",
            "ros2-rosbag2/talker_mcap/talker.mcap"]


def _library_counts(path: Path) -> dict[str, int]:
    """Topic -> message count from rosbags (bags) or the mcap summary (bare .mcap)."""
    if path.suffix == ".mcap":
        from mcap.reader import make_reader

        with open(path, "rb") as f:
            s = make_reader(f).get_summary()
            return {ch.topic: s.statistics.channel_message_counts.get(cid, 0)
                    for cid, ch in s.channels.items()}
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as r:
        return {k: v.msgcount for k, v in r.topics.items()}


@pytest.mark.parametrize("rel", FIXTURES)
def test_inspect_lists_topics_and_counts(fixtures_dir, rel):
    path = fixtures_dir / rel
    res = inspect_log(path)
    assert {t.name: t.count for t in res.topics} == _library_counts(path)
    assert not res.usable and "q1-4" in res.error
    out = CliRunner().invoke(cli, ["inspect", str(path)])
    assert out.exit_code == 0, out.output
    for t in res.topics:
        assert t.name in out.output and t.type in out.output
    js = CliRunner().invoke(cli, ["inspect", "--json", str(path)])
    assert js.exit_code == 0
    d = json.loads(js.output)
    assert {t["name"]: t["count"] for t in d["topics"]} == _library_counts(path)
    assert d["usable"] is False and d["needs"]["estimation"]


@pytest.mark.parametrize("rel", FIXTURES)
def test_reading_for_estimation_names_needed_channels_and_present_topics(fixtures_dir, rel):
    path = fixtures_dir / rel
    counts = _library_counts(path)
    with pytest.raises(MissingChannelsError) as info:
        read_log(path)
    msg = str(info.value)
    assert "missing channels q1-4 (/joint_states)" in msg
    assert "pa1-4" in msg and "pb1-4" in msg
    for topic, n in counts.items():
        assert f"{topic} (" in msg and f", {n} msgs)" in msg


@pytest.mark.parametrize("rel", ["evo/tf_example.bag", "ros2-rosbag2/talker_sqlite3",
                                 "ros2-rosbag2/only_topics.mcap"])
def test_estimate_command_fails_with_one_error_line(fixtures_dir, rel):
    if "estimate" not in COMMANDS:
        pytest.skip("the estimate command is not registered in this tree")
    path = fixtures_dir / rel
    out = CliRunner().invoke(cli, ["estimate", str(path)])
    assert out.exit_code == 1, out.output
    lines = [ln for ln in out.output.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("Error: "), out.output
    assert "q1-4" in lines[0] and "/joint_states" in lines[0]
    for topic in _library_counts(path):
        assert topic in lines[0]
