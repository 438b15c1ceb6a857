"""Channel maps: defaults load, templates expand, units convert, bad files are named."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hydrolog.errors import ConfigError
from hydrolog.io.channelmap import MAPS_DIR, UNITS, ChannelSpec, load_channel_map, parse_channel_map


@pytest.mark.parametrize("name", sorted(p.stem for p in MAPS_DIR.glob("*.toml")))
def test_every_recipe_map_loads_and_requires_the_angles(name):
    m = load_channel_map(name)
    assert m.required == ("q1", "q2", "q3", "q4")
    assert m.time.reference == "q1"
    assert len({s.channel for s in m.channels}) == len(m.channels)


def test_templates_expand_per_joint():
    m = load_channel_map("ros_default")
    assert m.spec("q3").topic == "/joint_states" and m.spec("q3").select == "j3"
    assert m.spec("pb2").topic == "/hydraulics/j2/pressure_b"
    assert m.spec("u4").select == 3
    q = load_channel_map("quarc_default")
    assert [q.spec(f"pa{i}").row for i in range(1, 5)] == [6, 7, 8, 9]
    assert q.spec("m_true").row == 23


def test_row_list_and_custom_joint_names():
    m = parse_channel_map({"joints": ["base", "boom"], "channels": [
        {"channel": "q{i}", "row": [7, 3], "unit": "deg", "required": True},
        {"channel": "pa{i}", "topic": "/{joint}/p", "field": "fluid_pressure", "unit": "bar"}]})
    assert [m.spec("q1").row, m.spec("q2").row] == [7, 3]
    assert m.spec("pa2").topic == "/boom/p"


@given(st.sampled_from(sorted(UNITS)), st.floats(-1e6, 1e6), st.floats(0.5, 2.0), st.floats(-10, 10))
def test_to_si_and_back(unit, x, scale, offset):
    s = ChannelSpec("q1", unit=unit, scale=scale, offset=offset)
    np.testing.assert_allclose(s.from_si(s.to_si([x])), [x], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(s.to_si([x]), [(x * scale + offset) * UNITS[unit][1]], rtol=1e-12)


def test_deg_and_bar_convert_to_si():
    m = load_channel_map("quarc_deg_bar")
    np.testing.assert_allclose(m.spec("q1").to_si([180.0]), [np.pi])
    np.testing.assert_allclose(m.spec("pa1").to_si([100.0]), [1e7])


@pytest.mark.parametrize("data,match", [
    ({"channels": [{"channel": "q1", "unit": "furlong"}]}, "unknown unit 'furlong'"),
    ({"channels": [{"channel": "q1", "colour": 1}]}, r"channels\[0\]: unknown key\(s\) colour"),
    ({"channels": [{"unit": "rad"}]}, "needs a 'channel'"),
    ({"channels": [{"channel": "q1"}, {"channel": "q1"}]}, "mapped twice: q1"),
    ({"time": {"source": "gps"}}, "time.source must be"),
    ({"time": {"max_gap": -1}}, "max_gap must be a positive"),
    ({"joints": []}, "non-empty list"),
    ({"wibble": 1}, r"unknown key\(s\) wibble"),
    ({"channels": [{"channel": "q1", "field": "a b["}]}, "bad field"),
])
def test_bad_maps_are_named(data, match):
    with pytest.raises(ConfigError, match=match):
        parse_channel_map(data, "bad.toml")


def test_unknown_map_name_lists_the_known_ones():
    with pytest.raises(ConfigError, match="ros_default"):
        load_channel_map("no_such_map")


def test_unreadable_toml(tmp_path):
    p = tmp_path / "m.toml"
    p.write_text("joints = [")
    with pytest.raises(ConfigError, match=str(p)):
        load_channel_map(p)
