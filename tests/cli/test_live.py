"""`hydrolog live --can` and `hydrolog sim-rig --can` through click, on python-can's virtual bus.

The virtual bus lives in one process, so the other side of each test (the emulator, or a live
loop for sim-rig) runs in a thread of the test process while CliRunner runs the command.
"""

import json
import re
import sys
import threading
import types
import uuid

import can
import numpy as np
import pytest
from can.interfaces.virtual import VirtualBus
from click.testing import CliRunner

from hydrolog.cli.main import cli


@pytest.fixture(scope="module")
def codec(rig):
    from hydrolog.live.adapter import CanCodec
    from hydrolog.live.config import dbc_path

    return CanCodec.from_dbc(dbc_path("lab4dof"))


@pytest.fixture
def channel():
    return f"cli-{uuid.uuid4().hex[:10]}"


@pytest.fixture
def scenario_file(tmp_path):
    p = tmp_path / "short.toml"
    p.write_text('name = "short"\ndescription = "cli test"\nduration = 2.0\n'
                 "load_schedule = [[0.0, 2.5]]\n[trajectory]\n"
                 "waypoints_deg = [[0, 20, -60, 10], [20, 40, -40, -10]]\nmove_time = 1.2\ndwell = 0.3\n")
    return p


class Emulator:
    """The rig emulator of the short scenario in a thread, on ``channel``."""

    @staticmethod
    def start(rig, codec, channel, *, lockstep=True, faults=(), duration=2.0):
        from hydrolog.live.emulator import Fault, RigEmulator
        from hydrolog.sim.scenario import scenario_from_dict

        sc = scenario_from_dict({"name": "short", "description": "", "duration": duration,
                                 "load_schedule": [[0.0, 2.5]],
                                 "trajectory": {"waypoints_deg": [[0, 20, -60, 10], [20, 40, -40, -10]],
                                                "move_time": 1.2, "dwell": 0.3}}, "short")
        bus = can.Bus(interface="virtual", channel=channel)
        emu = RigEmulator.from_scenario(bus, codec, rig, sc, lockstep=lockstep, command_timeout=1.5,
                                        faults=[Fault.parse(f) for f in faults])
        box, stop = {}, threading.Event()
        th = threading.Thread(target=lambda: box.setdefault("r", emu.run(duration, stop=stop)), daemon=True)
        th.start()

        def finish(wait=5.0):
            th.join(wait)  # it ends by itself: done, or no command for 1.5 s after a fault
            stop.set()
            th.join(5.0)
            bus.shutdown()
            return box.get("r")

        return finish


def _invoke(args):
    return CliRunner().invoke(cli, args)


def test_live_needs_can():
    res = _invoke(["live"])
    assert res.exit_code == 2 and "needs --can" in res.output


def test_live_against_the_emulator_records_a_log_that_replays(rig, codec, channel, tmp_path):
    from hydrolog.io import read_log

    finish = Emulator.start(rig, codec, channel)
    out = tmp_path / "run"
    res = _invoke(["live", "--can", "--interface", "virtual", "--channel", channel, "--controller", "diarc",
                   "--lockstep", "--duration", "1.975", "-o", str(out)])
    emu = finish()
    assert res.exit_code == 0, res.output
    assert "stopped: done" in res.output and "samples: 80" in res.output
    assert "payload:" in res.output and "loop: decode + step + encode" in res.output
    assert emu.stats["commands_received"] == 80
    log = read_log(tmp_path / "run.mcap")  # no suffix: MCAP
    assert len(log) == 80 and log.meta.extra.get("kind") == "live"
    rep = _invoke(["replay", str(tmp_path / "run.mcap"), "--controller", "diarc", "--json"])
    assert rep.exit_code == 0, rep.output
    assert max(json.loads(rep.output)["command"]["max_diff_v"]) <= 1e-9  # `hydrolog replay` gives u back


@pytest.mark.parametrize("fault, why", [
    ("silence@0.5", "Error: watchdog: no complete sensor sample for 1 s (lock-step); valves set to 0 V"),
    ("bad_length@0.5", "Error: malformed frame: frame Pressures1 (0x110) has 7 bytes"),
    ("angle_range@0.5", "Error: angle q1 (j1) = 2.0000 rad is outside"),
    ("error_frame@0.5", "Error: bus error: error frame received"),
])
def test_live_fault_exits_1_with_one_line(rig, codec, channel, tmp_path, fault, why):
    finish = Emulator.start(rig, codec, channel, faults=[fault])
    out = tmp_path / "fault.csv"
    res = _invoke(["live", "--can", "--channel", channel, "--controller", "pid", "--lockstep", "-o", str(out)])
    emu = finish()
    assert res.exit_code == 1
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(why), res.output
    assert f"record in {out}" in lines[0] and out.exists()
    assert not list(tmp_path.glob("*.spill"))  # the record written, its spill removed
    np.testing.assert_array_equal(emu.u[-1], np.zeros(4))  # the rig's valves ended at 0 V


def _register_bus(monkeypatch, interface: str, cls) -> None:
    """Register ``cls`` as python-can interface ``interface`` the way plugins are (can.interfaces.BACKENDS)."""
    mod = types.ModuleType(f"hydrolog_test_{interface}_bus")
    setattr(mod, cls.__name__, cls)
    monkeypatch.setitem(sys.modules, mod.__name__, mod)
    monkeypatch.setitem(can.interfaces.BACKENDS, interface, (mod.__name__, cls.__name__))
    monkeypatch.setattr(can.util, "VALID_INTERFACES", can.util.VALID_INTERFACES | {interface})


class _ExplodingBus(VirtualBus):
    def _recv_internal(self, timeout):
        self.n = getattr(self, "n", 0) + 1
        if self.n > 150:
            raise can.CanOperationError("transceiver fault")
        return super()._recv_internal(timeout)


def test_live_bus_exception_through_a_python_can_plugin_exits_1(rig, codec, channel, monkeypatch):
    """A bus class registered the way python-can plugins are (can.interfaces.BACKENDS)."""
    _register_bus(monkeypatch, "exploding", _ExplodingBus)
    finish = Emulator.start(rig, codec, channel)
    res = _invoke(["live", "--can", "--interface", "exploding", "--channel", channel, "--controller", "pid",
                   "--lockstep"])
    emu = finish()
    assert res.exit_code == 1
    assert res.output.strip() == "Error: bus error: transceiver fault; valves set to 0 V"
    np.testing.assert_array_equal(emu.u[-1], np.zeros(4))


class _DeafBus(VirtualBus):
    def send(self, msg, timeout=None):
        raise can.CanOperationError("no ACK")


def test_live_that_cannot_send_says_so_not_that_valves_are_zero(rig, codec, channel, monkeypatch):
    _register_bus(monkeypatch, "deaf", _DeafBus)
    finish = Emulator.start(rig, codec, channel)
    res = _invoke(["live", "--can", "--interface", "deaf", "--channel", channel, "--controller", "pid",
                   "--lockstep"])
    finish(wait=0.0)  # the emulator still waits for a first command: stop it
    assert res.exit_code == 1
    assert res.output.strip() == "Error: bus error on send: no ACK; no command was ever sent"


def test_unknown_interface_is_one_error_line():
    res = _invoke(["live", "--can", "--interface", "no-such-interface", "--channel", "x"])
    assert res.exit_code == 1
    assert res.output.startswith("Error: CAN bus no-such-interface:x: cannot open")


def test_observe_only_sends_nothing_and_reports_the_estimate(rig, codec, channel, tmp_path):
    settings = tmp_path / "live.toml"
    settings.write_text("[safety]\nwatchdog_periods = 40\n")  # real time on a loaded machine: 1 s
    listener = can.Bus(interface="virtual", channel=channel)
    finish = Emulator.start(rig, codec, channel, lockstep=False, duration=1.0)
    res = _invoke(["live", "--can", "--channel", channel, "--observe-only", "--duration", "0.5", "--json",
                   "--settings", str(settings)])
    emu = finish()
    heard = []
    while (m := listener.recv(timeout=0.0)) is not None:
        heard.append(m)
    listener.shutdown()
    assert res.exit_code == 0, res.output
    st = json.loads(res.output)
    assert st["frames_sent"] == 0 and st["observe_only"] and st["mass_kg"] is not None
    assert len(heard) == emu.stats["frames_sent"]
    assert not any(codec.is_command(m.arbitration_id) for m in heard)


def test_emulate_runs_a_scenario_in_process(scenario_file):
    res = _invoke(["live", "--can", "--emulate", str(scenario_file), "--controller", "pid", "--json"])
    assert res.exit_code == 0, res.output
    st = json.loads(res.output)
    assert st["samples"] == 80 and st["lockstep"] and not st["fault"]
    assert st["ci95_kg"][0] <= st["mass_kg"] <= st["ci95_kg"][1]
    seg = st["estimation"]["segments"]
    assert len(seg) == 1 and seg[0]["true_mass_kg"] == 2.5 and seg[0]["mass_kg"] == st["mass_kg"]


def test_emulate_human_summary_lists_segments(scenario_file, tmp_path):
    res = _invoke(["live", "--can", "--emulate", str(scenario_file), "--controller", "pid", "--plant-rig",
                   "lab4dof", "--duration", "1.0", "-o", str(tmp_path / "x.csv")])
    assert res.exit_code == 0, res.output
    assert "samples: 40" in res.output
    assert re.search(r"segment +0\.00- +0\.9\d s: true 2\.50 kg, estimate \d\.\d{3} kg", res.output), res.output
    assert f"record: {tmp_path / 'x.csv'}" in res.output


@pytest.mark.parametrize("failure, said", [
    ("write", "Error: {out}: No space left on device; the record so far (40 samples) is in "),
    ("ctrl-c", "Error: interrupted; the record so far (40 samples) is in "),
])
def test_a_record_that_cannot_be_written_keeps_its_spill_and_names_it(scenario_file, tmp_path, monkeypatch,
                                                                      failure, said):
    from hydrolog.errors import LogWriteError
    from hydrolog.io import read_log
    from hydrolog.live.session import EmulatedRun

    out = tmp_path / "x.csv"

    def write(self, path, meta_extra=None):
        if failure == "ctrl-c":
            raise KeyboardInterrupt
        raise LogWriteError(f"{path}: No space left on device")

    monkeypatch.setattr(EmulatedRun, "write", write)
    res = _invoke(["live", "--can", "--emulate", str(scenario_file), "--duration", "1.0", "-o", str(out)])
    assert res.exit_code == 1
    (spill,) = tmp_path.glob("x.csv.*.spill")
    assert res.stderr.strip().splitlines() == [said.format(out=out) + f"{spill}: hydrolog convert {spill} -o {out}"]
    assert not out.exists()
    monkeypatch.undo()
    assert _invoke(["convert", str(spill), "-o", str(out)]).exit_code == 0
    assert len(read_log(out)) == 40


def _sim_rig_against_a_live_loop(rig, codec, channel, scenario_file, max_samples):
    """``sim-rig --lockstep`` for 1 s against a PID live loop (in a thread) that stops after
    ``max_samples`` periods; returns (CLI result, the loop's result)."""
    from hydrolog.control import make_controller
    from hydrolog.live.config import load_live_config
    from hydrolog.live.loop import LiveLoop

    bus = can.Bus(interface="virtual", channel=channel)
    loop = LiveLoop(bus, codec, rig, make_controller("pid", rig), load_live_config(), lockstep=True)
    box = {}
    th = threading.Thread(target=lambda: box.setdefault("r", loop.run(max_samples=max_samples)),
                          daemon=True)
    th.start()
    res = _invoke(["sim-rig", "--can", "--interface", "virtual", "--channel", channel, "--scenario",
                   str(scenario_file), "--duration", "1.0", "--lockstep"])
    th.join(10.0)
    bus.shutdown()
    return res, box


def test_sim_rig_serves_a_live_loop(rig, codec, channel, scenario_file):
    res, box = _sim_rig_against_a_live_loop(rig, codec, channel, scenario_file, 40)
    assert res.exit_code == 0, res.output
    assert "stopped: done" in res.output and "periods: 40" in res.output
    assert "40 valve commands received" in res.output
    assert box["r"].stats["samples"] == 40 and not box["r"].stats["fault"]


def test_sim_rig_lockstep_whose_partner_falls_silent_exits_1(rig, codec, channel, scenario_file):
    res, _ = _sim_rig_against_a_live_loop(rig, codec, channel, scenario_file, 10)  # partner stops after 10
    assert res.exit_code == 1, res.output
    assert "stopped: no valve command within" in res.output
    assert res.stderr.strip().splitlines()[-1].startswith("Error: the live side fell silent: no valve command")


def test_sim_rig_bad_fault_is_one_error_line(channel):
    res = _invoke(["sim-rig", "--can", "--channel", channel, "--fault", "meltdown@1"])
    assert res.exit_code == 1
    assert res.output.strip().startswith("Error: --fault: unknown kind 'meltdown'")


@pytest.mark.parametrize("how, said", [("ctrl-c", "stopped: interrupted (Ctrl-C)"),
                                       ("sigterm", "stopped: stopped by SIGTERM")])
def test_ctrl_c_stops_cleanly_with_zero_volt_and_a_complete_record(rig, codec, channel, tmp_path, monkeypatch,
                                                                   how, said):
    """Ctrl-C (KeyboardInterrupt), or SIGTERM, at the 21st sample: valves to 0 V, the record of the
    20 samples before it written and readable, exit 0."""
    import os
    import signal

    from hydrolog.control import base
    from hydrolog.io import read_log

    def make(rig_, **opts):
        inner = base.make_controller("pid", rig_)

        class Interrupted:
            name = "pid"

            def __init__(self):
                self.k = 0

            def reset(self):
                inner.reset()

            def step(self, sample):
                self.k += 1
                if self.k == 21:
                    if how == "sigterm":
                        os.kill(os.getpid(), signal.SIGTERM)  # the handler raises at the next bytecode
                    else:
                        raise KeyboardInterrupt
                return inner.step(sample)

            def diagnostics(self):
                return {}

        return Interrupted()

    mod = types.ModuleType("hydrolog_test_ctrl_c")
    mod.make = make
    monkeypatch.setitem(sys.modules, mod.__name__, mod)
    monkeypatch.setitem(base.CONTROLLERS, "ctrl-c", f"{mod.__name__}:make")
    finish = Emulator.start(rig, codec, channel)
    term_before = signal.getsignal(signal.SIGTERM)
    out = tmp_path / "interrupted.mcap"
    res = _invoke(["live", "--can", "--channel", channel, "--controller", "ctrl-c", "--lockstep", "-o", str(out)])
    emu = finish()
    assert res.exit_code == 0, res.output
    assert said in res.output and "samples: 20" in res.output, res.output
    assert signal.getsignal(signal.SIGTERM) is term_before  # the CLI put the previous handler back
    log = read_log(out)
    assert len(log) == 20 and log.frame[[f"u{i}" for i in range(1, 5)]].notna().all().all()
    assert not list(tmp_path.glob("*.spill"))
    np.testing.assert_array_equal(emu.u[-1], np.zeros(4))
