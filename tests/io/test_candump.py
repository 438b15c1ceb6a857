"""The bulk candump path (hydrolog.io.candump) against python-can + cantools, on candump logs of
every kind made here: hydrolog's writer, python-can's own Logger, hand-edited lines (direction
flags, extended ids, ids the DBC lacks, frames of the wrong length, dropouts), and lines only
python-can takes (remote, error and CAN FD frames, blank lines), where the path steps aside."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import hydrolog.io.canlog as canlog
from hydrolog.io import candump, read_log, write_log

from .conftest import make_log


def _python_can(path):
    saved = canlog._read_candump_bulk
    canlog._read_candump_bulk = lambda *a: (None, {}, 0)
    try:
        return read_log(path)
    finally:
        canlog._read_candump_bulk = saved


def _same(a, b):
    assert list(a.frame.columns) == list(b.frame.columns)
    np.testing.assert_array_equal(a.frame.to_numpy(), b.frame.to_numpy())
    assert a.meta.issues == b.meta.issues


def _hydrolog_log(d: Path, n=300, seed=0) -> Path:
    p = d / f"h{seed}.log"
    log = make_log(n=n, seed=seed)
    log.frame.loc[5:9, "pa3"] = np.nan           # a dropout: the DBC's "NaN" choice
    write_log(log, p)
    return p


def _python_can_logger(d: Path) -> Path:
    import can
    import cantools

    from hydrolog.io.channelmap import DBC_DIR

    db = cantools.database.load_file(str(DBC_DIR / "lab4dof.dbc"))
    p = d / "pc.log"
    w = can.Logger(str(p))
    rng = np.random.default_rng(1)
    for k in range(200):
        for m in db.messages:
            vals = {s.name: float(rng.uniform(-1, 1)) for s in m.signals}
            w.on_message_received(can.Message(timestamp=1.7e9 + k * 0.025 + rng.uniform(0, 1e-3),
                                              arbitration_id=m.frame_id, data=m.encode(vals),
                                              is_extended_id=False, channel="vcan0"))
    w.stop()
    return p


def _edited(src: Path, d: Path, name: str, edit) -> Path:
    lines = src.read_text().splitlines()
    p = d / name
    p.write_text("\n".join(edit(lines)) + "\n")
    return p


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("candump")
    base = _hydrolog_log(d)
    bulk = [base, _hydrolog_log(d, n=900, seed=3), _python_can_logger(d),
            _edited(base, d, "nodir.log", lambda ls: [ln.rsplit(" ", 1)[0] if ln.endswith(" R") else ln
                                                      for ln in ls]),
            _edited(base, d, "mixed.log", lambda ls: [ln.replace(" R", " T") if k % 3 else ln
                                                      for k, ln in enumerate(ls)]),
            _edited(base, d, "unknown.log", lambda ls: ls[:50] + ["(1700000000.100000) can0 7FF#0102 R",
                                                                  "(1700000000.100001) can0 1ABCDEF0#00 R"] + ls[50:]),
            _edited(base, d, "short.log", lambda ls: [ln.replace("#", "#", 1)[:-4] + " R" if k == 30 else ln
                                                      for k, ln in enumerate(ls)]),
            _edited(base, d, "ext.log", lambda ls: [ln.replace(" can0 100#", " can0 00000100#") for ln in ls]),
            _edited(base, d, "long.log", lambda ls: [ln.replace(" R", "0011 R") if " 118#" in ln and k < 100
                                                     else ln for k, ln in enumerate(ls)])]
    aside = [_edited(base, d, "remote.log", lambda ls: ls[:20] + ["(1700000000.500000) can0 100#R"] + ls[20:]),
             _edited(base, d, "error.log", lambda ls: ls[:20] + ["(1700000000.500000) can0 20000080#0000000000000000"]
                     + ls[20:]),
             _edited(base, d, "fd.log", lambda ls: ls[:20] + ["(1700000000.500000) can0 123##10011"] + ls[20:]),
             _edited(base, d, "blank.log", lambda ls: ls[:20] + [""] + ls[20:])]
    return bulk, aside


def test_bulk_read_equals_python_can_and_cantools(logs):
    bulk, aside = logs
    for p in bulk + aside:
        _same(read_log(p), _python_can(p))


def test_compact_columns_are_the_float64_table_bit_for_bit(logs, tmp_path):
    from hydrolog.io.canlog import read_can_log
    from hydrolog.io.csvlog import write_csv_table
    from hydrolog.io.scaled import ScaledDtype

    bulk, aside = logs
    for p in bulk + aside:
        new, old = read_can_log(p), read_can_log(p, compact_columns=False)
        assert all(dt == np.float64 for dt in old.frame.dtypes)
        assert list(new.frame.columns) == list(old.frame.columns) and new.meta == old.meta
        np.testing.assert_array_equal(new.frame.to_numpy(float).view(np.int64),
                                      old.frame.to_numpy(float).view(np.int64))
        write_csv_table(new.frame, tmp_path / "new.csv")
        write_csv_table(old.frame, tmp_path / "old.csv")
        assert (tmp_path / "new.csv").read_bytes() == (tmp_path / "old.csv").read_bytes()
        kinds = {c: isinstance(dt, ScaledDtype) for c, dt in new.frame.dtypes.items()}
        assert not kinds["t"]
        if p.name == "short.log":         # one frame dropped: its row of those signals is interpolated
            assert sum(not v for v in kinds.values()) == 1 + 2, kinds
        elif p.name != "pc.log":          # every frame of a sample at one stamp: all compact
            assert all(v for c, v in kinds.items() if c != "t"), (p.name, kinds)
            assert new.frame.memory_usage(index=False).sum() < 0.6 * old.frame.memory_usage(index=False).sum()
    # python-can's logger stamps each frame on its own: only the reference's frame lands exactly,
    # the others are interpolated and stay float64
    pc = read_can_log(bulk[2]).frame
    assert isinstance(pc["q2"].dtype, ScaledDtype) and pc["pa1"].dtype == np.float64


def test_bulk_path_takes_the_plain_logs_and_steps_aside_for_the_rest(logs):
    bulk, aside = logs
    for p in bulk:
        with open(p, "rb") as f:
            for block in candump.blocks(f):
                candump.parse_block(block)
    for p in aside:
        with open(p, "rb") as f:
            with pytest.raises(candump.NotBulk):
                for block in candump.blocks(f):
                    candump.parse_block(block)


def test_parsed_lines_equal_python_can_messages(logs):
    import can

    for p in logs[0]:
        msgs = list(can.LogReader(str(p)))
        with open(p, "rb") as f:
            parts = [candump.parse_block(b) for b in candump.blocks(f)]
        t = np.concatenate([x[0] for x in parts])
        ids = np.concatenate([x[1] for x in parts])
        n = np.concatenate([x[2] for x in parts])
        data = np.concatenate([x[3] for x in parts])
        np.testing.assert_array_equal(t, [m.timestamp for m in msgs])
        np.testing.assert_array_equal(ids, [m.arbitration_id for m in msgs])
        assert [bytes(data[k, :n[k]]) for k in range(len(msgs))] == [bytes(m.data) for m in msgs]


def test_blocks_split_on_whole_lines(tmp_path, monkeypatch):
    monkeypatch.setattr(candump, "BLOCK", 100)
    p = _hydrolog_log(tmp_path, n=50)
    with open(p, "rb") as f:
        parts = list(candump.blocks(f))
    assert b"".join(parts) == p.read_bytes() and all(b.endswith(b"\n") for b in parts)
    _same(read_log(p), _python_can(p))


def test_bulk_decoder_declines_signals_it_does_not_take():
    import cantools

    db = cantools.database.load_string('''VERSION ""
BS_:
BU_: A
BO_ 1 M: 8 A
 SG_ big : 7|16@0- (1,0) [0|0] "" A
 SG_ odd : 16|12@1+ (0.5,0) [0|0] "" A
 SG_ ok : 32|16@1- (0.25,1) [0|0] "rad" A
''', "dbc")
    m = db.get_message_by_name("M")
    assert candump.bulk_decoder(m, ["big"]) is None and candump.bulk_decoder(m, ["odd"]) is None
    dec = candump.bulk_decoder(m, ["ok"])
    data = np.array([list(m.encode({"big": 0, "odd": 0, "ok": v})) for v in (-3.0, 0.0, 2.5)], np.uint8)
    assert dec(data)[:, 0].tolist() == [m.decode(bytes(r))["ok"] for r in data]
