"""One CAN resolver (hydrolog.io.canmap) for the CAN log reader, the converter and live mode:
the same map and DBC give the same routes and the same errors everywhere."""

from __future__ import annotations

import numpy as np
import pytest

from hydrolog.errors import ConfigError
from hydrolog.io import read_log, write_log
from hydrolog.io.canmap import routes_from_dbc, routes_from_map, unit_factor
from hydrolog.io.channelmap import DBC_DIR, MAPS_DIR, load_channel_map
from hydrolog.live.adapter import CanCodec

from .conftest import make_log


def _map(tmp_path, text_change=None, dbc_change=None, name="m"):
    dbc = (DBC_DIR / "lab4dof.dbc").read_text()
    if dbc_change:
        dbc = dbc_change(dbc)
    (tmp_path / f"{name}.dbc").write_text(dbc)
    m = (MAPS_DIR / "can_default.toml").read_text().replace('dbc = "lab4dof.dbc"', f'dbc = "{name}.dbc"')
    if text_change:
        m = text_change(m)
    (tmp_path / f"{name}.toml").write_text(m)
    return tmp_path / f"{name}.toml", tmp_path / f"{name}.dbc"


def _errors(tmp_path, map_path, dbc_path):
    """The error of the reader and of live mode for one map and DBC."""
    log = tmp_path / "bus.log"
    if not log.exists():
        write_log(make_log(n=40), log)
    with pytest.raises(ConfigError) as offline:
        read_log(log, map_path)
    with pytest.raises(ConfigError) as live:
        CanCodec.from_dbc(dbc_path, channel_map=load_channel_map(map_path))
    return str(offline.value), str(live.value)


def test_an_optional_signal_the_dbc_lacks_fails_offline_as_live(tmp_path):
    m, d = _map(tmp_path, dbc_change=lambda t: t.replace(" SG_ ps :", " SG_ p_supply :")
                .replace("VAL_ 280 ps ", "VAL_ 280 p_supply "))
    offline, live = _errors(tmp_path, m, d)
    assert offline == live
    assert "no signal ps (for ps)" in offline and "p_supply" in offline and str(d) in offline


def test_a_signal_in_two_messages_must_be_named_offline_as_live(tmp_path):
    extra = '\nBO_ 400 Spare: 8 RIG\n SG_ q1 : 0|32@1- (1e-06,0) [-2147.483647|2147.483647] "rad" HOST\n'
    m, d = _map(tmp_path, dbc_change=lambda t: t.replace("\nBO_ 256 ", extra + "\nBO_ 256 ", 1))
    offline, live = _errors(tmp_path, m, d)
    assert offline == live and "is in 2 DBC messages" in offline and "name the message" in offline


def test_a_message_that_does_not_carry_the_signal_fails_offline_as_live(tmp_path):
    m, d = _map(tmp_path, text_change=lambda t: t.replace('channel = "ps"\nsignal = "ps"',
                                                          'channel = "ps"\nmessage = "Pressures1"\nsignal = "ps"'))
    offline, live = _errors(tmp_path, m, d)
    assert offline == live and "no signal Pressures1.ps" in offline


def test_scale_and_offset_mean_the_same_offline_and_live(tmp_path):
    """A map entry in bar with an offset: the reader's table and live mode's decoded frame agree."""
    change = lambda t: t.replace('channel = "ps"\nsignal = "ps"\nunit = "Pa"',  # noqa: E731
                                 'channel = "ps"\nsignal = "ps"\nunit = "bar"\nscale = 1e-5\noffset = 0.5')
    m, d = _map(tmp_path, text_change=change)
    cmap = load_channel_map(m)
    src = make_log(n=40, nan_at=None)
    log = tmp_path / "bus.log"
    write_log(src, log)       # written with the default map: ps in Pa
    got = read_log(log, m)
    codec = CanCodec.from_dbc(d, channel_map=cmap)
    (fid,) = [f for f in codec.sensor_ids if codec.message_name(f) == "SupplyPressure"]
    frames = dict(codec.encode_sensors({"ps": 8e6}))
    live_ps = codec.decode(fid, frames[fid])["ps"]
    route = next(r for r in codec.routes if r.channel == "ps")
    np.testing.assert_allclose(route.to_si(route.from_si(8e6)), 8e6)
    np.testing.assert_allclose(got.frame["ps"].to_numpy(), (np.round(src.frame["ps"]) * 1e-5 + 0.5) * 1e5,
                               rtol=1e-12)
    assert live_ps == pytest.approx(route.to_si(route.from_si(8e6)), rel=1e-9)


def test_map_and_name_routes_agree_on_the_lab_dbc():
    from hydrolog.io.canmap import load_dbc

    db = load_dbc(DBC_DIR / "lab4dof.dbc")
    by_map = {(r.channel, r.message, r.signal, r.frame_id, r.factor) for r in
              routes_from_map(load_channel_map("can_default"), db) if r.channel != "m_true"}
    by_name = {(r.channel, r.message, r.signal, r.frame_id, r.factor) for r in routes_from_dbc(db, 4)}
    assert by_map == by_name and len(by_map) == 21


@pytest.mark.parametrize("unit,factor", [("rad", 1.0), ("deg", np.pi / 180), ("bar", 1e5), ("BAR", 1e5),
                                         ("kpa", 1e3), ("MPa", 1e6), ("mV", 1e-3), ("v", 1.0)])
def test_one_unit_table_for_dbc_units(unit, factor):
    assert unit_factor(unit, "x") == pytest.approx(factor)


def test_unknown_dbc_unit_is_named():
    with pytest.raises(ConfigError, match="M.q1: unknown unit 'furlong'"):
        unit_factor("furlong", "DBC signal M.q1")
