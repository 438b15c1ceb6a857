"""Live mode's record on disk (docs/live.md, "The record"): a spilled run records what a run
in memory records and writes the same bytes; a spill that cannot be written stops the run
with 0 V; a run killed hard leaves a spill that converts to the first rows of an
uninterrupted run's record; a clean end leaves no spill."""

import dataclasses
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from hydrolog.cli.main import cli
from hydrolog.control import make_controller
from hydrolog.errors import LogWriteError
from hydrolog.io import read_log
from hydrolog.io import spill as spill_mod
from hydrolog.io.spill import Spill, spill_info
from hydrolog.live.session import run_emulated

from .conftest import short_scenario

TIMING = ["loop_ms"]  # wall-clock figures: the one column two runs may not share


def _emulated(rig, codec, live_config, **kw):
    return run_emulated(rig, short_scenario(2.0), make_controller("diarc", rig), live_config, codec, **kw)


def test_a_spilled_run_records_and_writes_what_a_run_in_memory_does(rig, codec, live_config, tmp_path):
    mem = _emulated(rig, codec, live_config)
    run = _emulated(rig, codec, live_config, spill=tmp_path / "r.spill", spill_meta={"bus": "virtual"})
    assert mem.live.spill is None and run.live.spill == tmp_path / "r.spill"
    info = spill_info(run.live.spill)
    assert info.rows == run.live.stats["samples"] == 80 and info.header["meta"] == {"bus": "virtual"}
    keep = [c for c in mem.live.columns if c not in TIMING]
    j = [mem.live.columns.index(c) for c in keep]
    np.testing.assert_array_equal(run.live.table[:, j], mem.live.table[:, j])
    np.testing.assert_array_equal(run.live.column("m_hat"), mem.live.column("m_hat"))
    assert run.estimation() == mem.estimation()
    # the same rows written from the spill and from memory: the same bytes
    in_memory = dataclasses.replace(run, live=dataclasses.replace(run.live, rows=run.live.table, spill=None))
    (tmp_path / "spill").mkdir()
    for name in ("x.csv", "x.mcap"):
        a, b = run.write(tmp_path / "spill" / name), in_memory.write(tmp_path / name)
        assert a.read_bytes() == b.read_bytes(), name
    assert (tmp_path / "spill" / "x.meta.json").read_bytes() == (tmp_path / "x.meta.json").read_bytes()


def test_a_spill_that_cannot_be_written_stops_the_run_with_zero_volt(rig, codec, live_config, tmp_path,
                                                                    monkeypatch, channel, listener_factory):
    real = Spill.append

    def full_disk(self, rows):
        if self.rows >= 40:
            raise LogWriteError(f"{self.path}: cannot write the live record's spill: No space left on device")
        real(self, rows)

    monkeypatch.setattr(Spill, "append", full_disk)
    monkeypatch.setattr(spill_mod, "FLUSH_S", 0.25)  # a write every 10 rows: the disk fills mid-run
    lst = listener_factory(channel)
    run = _emulated(rig, codec, live_config, spill=tmp_path / "r.spill", channel=channel)
    cmds = [codec.decode_command(bytes(m.data)) for m in lst.close() if codec.is_command(m.arbitration_id)]
    st = run.live.stats
    assert st["fault"] and st["stop_reason"].startswith(f"record: {tmp_path / 'r.spill'}: cannot write")
    assert st["valves_zeroed"] is True and st["samples"] < 80
    np.testing.assert_array_equal(cmds[-1], np.zeros(4))
    assert np.any(np.abs(np.array(cmds[:-1])) > 0.01)


def _live(args, cwd):
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    return subprocess.Popen([sys.executable, "-m", "hydrolog", *args], cwd=cwd, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def test_a_run_killed_hard_leaves_a_spill_that_converts_to_the_first_rows_of_its_record(tmp_path):
    args = ["live", "--can", "--emulate", "load_steps", "--duration", "20", "--controller", "diarc"]
    proc = _live(args + ["-o", "killed.csv"], tmp_path)
    deadline = time.monotonic() + 120
    rows = 0
    while time.monotonic() < deadline and proc.poll() is None:
        spills = list(tmp_path.glob("killed.csv.*.spill"))
        if spills:
            try:
                rows = spill_info(spills[0]).rows
            except Exception:  # the header not written yet
                rows = 0
            if rows >= 80:
                break
        time.sleep(0.002)
    assert proc.poll() is None, f"the run ended before it could be killed: {proc.stderr.read().decode()}"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    proc.stderr.close()
    assert not (tmp_path / "killed.csv").exists()
    (spill,) = tmp_path.glob("killed.csv.*.spill")
    res = CliRunner().invoke(cli, ["convert", str(spill), "-o", str(tmp_path / "recovered.csv")])
    assert res.exit_code == 0, res.output
    ref = CliRunner().invoke(cli, args + ["-o", str(tmp_path / "whole.csv")])
    assert ref.exit_code == 0, ref.output
    got, whole = read_log(tmp_path / "recovered.csv"), read_log(tmp_path / "whole.csv")
    n = len(got)
    assert rows <= n < len(whole) == 800
    # every column the rig records (m_true is the emulator's truth, joined at the end)
    assert list(got.frame.columns) == [c for c in whole.frame.columns if c != "m_true"]
    keep = [c for c in got.frame.columns if c not in TIMING]
    assert got.frame[keep].to_numpy().tobytes() == whole.frame[keep].to_numpy()[:n].tobytes()
    assert np.isfinite(got.frame["loop_ms"].to_numpy()).all()
    assert got.meta.rig == "lab4dof" and got.meta.extra["controller"] == "diarc"
    assert not list(tmp_path.glob("whole.csv.*.spill"))  # the clean end removed its spill
