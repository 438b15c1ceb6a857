"""Traces open well in Foxglove and PlotJuggler: every estimator quantity is a topic of its own
name, events have their own topic, stamps are the log's own time base (hydrolog/io/tracetopics.py)."""

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from hydrolog.cli.main import cli
from hydrolog.io import read_log, write_log
from hydrolog.io.tracetopics import column_of, topic_of
from hydrolog.sim import SIM_EPOCH

SAMPLES = Path(__file__).resolve().parents[2] / "sample_logs"


@pytest.mark.parametrize("column", ["m_hat", "m_lo", "m_hi", "m_true", "excitation", "t", "theta_m_t",
                                    "theta_Fc1", "ucmd3"])
def test_every_column_has_a_topic_and_back(column):
    assert column_of(topic_of(column, "/hydrolog"), "/hydrolog") == column
    assert column_of(topic_of(column, "/hydrolog/"), "/hydrolog") == column


def test_reserved_names_are_refused_and_other_topics_are_no_columns():
    for bad in ("events", "meta", "a/b", ""):
        with pytest.raises(ValueError, match="cannot be written as a topic"):
            topic_of(bad, "/hydrolog")
    for other in ("/hydrolog/events", "/hydrolog/meta", "/hydrolog/extra", "/joint_states",
                  "/hydrolog/payload/other", "/hydrolog/a/b"):
        assert column_of(other, "/hydrolog") is None


@pytest.fixture(scope="module")
def trace(tmp_path_factory):
    d = tmp_path_factory.mktemp("trace")
    out = d / "trace.mcap"
    res = CliRunner().invoke(cli, ["estimate", str(SAMPLES / "load_steps.mcap"), "-o", str(out), "--json"])
    assert res.exit_code == 0, res.output
    return out, json.loads(res.output)


def test_estimate_trace_is_read_by_name_with_the_mcap_library_alone(trace):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path, stats = trace
    series: dict[str, list] = {}
    stamps: dict[str, list] = {}
    events = []
    with open(path, "rb") as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, ch, msg, dec in r.iter_decoded_messages():
            if ch.topic == "/hydrolog/events":
                assert schema.name == "std_msgs/msg/String"
                events.append((msg.log_time, json.loads(dec.data)))
            elif ch.topic.startswith("/hydrolog/"):
                assert schema.name == "std_msgs/msg/Float64"
                series.setdefault(ch.topic, []).append(dec.data)
                stamps.setdefault(ch.topic, []).append(msg.log_time)
            elif ch.topic == "/joint_states":
                stamps.setdefault(ch.topic, []).append(msg.log_time)
    mass = np.array(series["/hydrolog/payload/mass"])
    lo, hi = np.array(series["/hydrolog/payload/ci95_low"]), np.array(series["/hydrolog/payload/ci95_high"])
    assert mass[-1] == pytest.approx(stats["mass_kg"]) and [lo[-1], hi[-1]] == pytest.approx(stats["ci95_kg"])
    assert np.all(lo <= mass) and np.all(mass <= hi)
    assert "/hydrolog/theta/m_t" in series and "/hydrolog/excitation" in series
    assert "/hydrolog/payload/true_mass" in series
    # the events, by name, at their own time on the log's time base
    assert stats["events"], "the load_steps sample has load changes"
    assert [e["kind"] for _, e in events] == [e["kind"] for e in stats["events"]]
    t0 = stamps["/joint_states"][0]
    for at, e in events:
        assert (at - t0) / 1e9 == pytest.approx(e["t"], abs=1e-6)
        assert e["kind"] == "load_change" and "m_before_kg" in e
    # the rows keep the log's own time base: a simulated log starts at the documented epoch
    assert t0 == pytest.approx(SIM_EPOCH * 1e9, abs=1e3)
    assert stamps["/hydrolog/payload/mass"] == stamps["/joint_states"]


def test_the_trace_reads_back_and_opens_in_inspect_and_report(trace, tmp_path):
    path, stats = trace
    back = read_log(path)
    assert {"m_hat", "m_lo", "m_hi", "excitation", "theta_m_t", "m_true"} <= set(back.frame.columns)
    assert back.frame["m_hat"].iloc[-1] == pytest.approx(stats["mass_kg"])
    assert [e["t"] for e in back.meta.extra["events"]] == pytest.approx([e["t"] for e in stats["events"]])
    assert back.meta.start_time == pytest.approx(SIM_EPOCH)
    ins = CliRunner().invoke(cli, ["inspect", str(path), "--json"])
    assert ins.exit_code == 0, ins.output
    assert "m_hat" in ins.output and "/hydrolog/payload/mass" in ins.output
    rep = CliRunner().invoke(cli, ["report", str(path), "-o", str(tmp_path / "rep")])
    assert rep.exit_code == 0, rep.output
    assert (tmp_path / "rep" / "summary.json").is_file()


def test_bags_carry_the_same_named_topics(tmp_path):
    from rosbags.highlevel import AnyReader

    log = read_log(SAMPLES / "p2p_5kg.csv")
    log = log.with_meta(extra={**log.meta.extra, "events": [{"t": 1.0, "kind": "load_change"}]})
    for name in ("x.bag", "ros2"):
        p = write_log(log, tmp_path / name)
        with AnyReader([Path(p)]) as r:
            topics = {c.topic: c.msgtype for c in r.connections}
        assert topics["/hydrolog/payload/true_mass"] == "std_msgs/msg/Float64"
        assert topics["/hydrolog/events"] == "std_msgs/msg/String"
        back = read_log(p)
        np.testing.assert_array_equal(back.frame["m_true"], 5.0)
        np.testing.assert_array_equal(back.t, log.t)
