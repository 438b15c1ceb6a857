"""The live loop against the rig emulator on python-can's virtual bus: lock-step runs, replay of the
record to 1e-9 V, and every fault ending with 0 V on every valve."""

import can
import numpy as np
import pytest
from can.interfaces.virtual import VirtualBus

from hydrolog.control import make_controller
from hydrolog.errors import LiveError
from hydrolog.live.emulator import Fault
from hydrolog.live.loop import LiveLoop, format_status
from hydrolog.live.session import open_bus, run_emulated
from hydrolog.step import Sample

from .conftest import short_scenario


def _samples(frame, n=4):
    for _, r in frame.iterrows():
        col = lambda k: np.array([r[f"{k}{i}"] for i in range(1, n + 1)])  # noqa: E731
        yield Sample(t=r["t"], q=col("q"), pa=col("pa"), pb=col("pb"), qref=col("qref"), ps=r["ps"])


@pytest.fixture(scope="module")
def diarc_run(rig):
    """3 s of lock-step DIARC with a 2.5 kg payload (shared by the checks below)."""
    from hydrolog.live.adapter import CanCodec
    from hydrolog.live.config import dbc_path, load_live_config

    codec = CanCodec.from_dbc(dbc_path("lab4dof"))
    return run_emulated(rig, short_scenario(3.0), make_controller("diarc", rig), load_live_config(), codec)


def test_lockstep_run_completes_every_period(diarc_run):
    st = diarc_run.live.stats
    assert not st["fault"] and st["stop_reason"] == "done"
    assert st["samples"] == 120 and st["incomplete_periods"] == 0
    assert st["frames_sent"] == 121  # one command per sample, then 0 V at the end
    assert diarc_run.emulator.stats["commands_received"] == 120


def test_emulator_applied_exactly_what_was_sent(diarc_run):
    frame = diarc_run.live.to_frame()
    sent = frame[[f"usent{i}" for i in range(1, 5)]].to_numpy()
    np.testing.assert_array_equal(diarc_run.emulator.u, sent)  # lock-step zero-order hold, in order
    cmd = frame[[f"u{i}" for i in range(1, 5)]].to_numpy()
    assert np.max(np.abs(sent - cmd)) <= 0.5e-3 + 1e-12  # the DBC's 1 mV step (no rate limiting here)


def test_record_replays_to_the_same_commands(diarc_run, rig, tmp_path):
    """The controller saw the decoded values and those are recorded: a fresh controller fed the
    record (also after a write/read round trip) gives back every command to 1e-9 V."""
    from hydrolog.io import read_log, write_log

    log = diarc_run.live.to_log()
    path = write_log(log, tmp_path / "live.csv")
    for frame in (log.frame, read_log(path).frame):
        ctrl = make_controller("diarc", rig)
        ctrl.reset()
        u = np.array([ctrl.step(s) for s in _samples(frame)])
        np.testing.assert_allclose(u, frame[[f"u{i}" for i in range(1, 5)]].to_numpy(), rtol=0, atol=1e-9)


def test_record_replays_through_hydrolog_replay(diarc_run, rig):
    from hydrolog.replay import replay_log

    log = diarc_run.live.to_log()
    res = replay_log(log, rig, controller="diarc")
    assert max(res.stats["command"]["max_diff_v"]) <= 1e-9
    np.testing.assert_allclose(res.trace.frame["m_hat"].to_numpy(), log.frame["m_hat"].to_numpy(), rtol=0, atol=1e-12)


def test_estimate_is_recorded_and_moves_towards_the_payload(diarc_run):
    frame = diarc_run.live.to_frame()
    m = frame["m_hat"].to_numpy()
    assert np.all(np.isfinite(m))
    assert abs(m[-1] - 2.5) < abs(m[0] - 2.5)
    assert np.all(frame["m_lo"] <= frame["m_hat"]) and np.all(frame["m_hat"] <= frame["m_hi"])


def test_emulated_record_carries_the_truth_and_its_segment_figures(rig, codec, live_config):
    sc = short_scenario(2.0, schedule=((0.0, 0.0), (1.0, 5.0)))
    run = run_emulated(rig, sc, make_controller("pid", rig), live_config, codec)
    m_true = run.to_log().frame["m_true"].to_numpy()
    np.testing.assert_array_equal(m_true, np.where(np.arange(80) * 0.025 < 1.0 - 1e-9, 0.0, 5.0))
    segs = run.estimation()["segments"]
    assert [s["true_mass_kg"] for s in segs] == [0.0, 5.0]
    assert segs[1]["t_start_s"] == pytest.approx(1.0)


def test_status_line_names_estimate_interval_and_timing(diarc_run):
    st = diarc_run.live.stats
    line = format_status({"t": 2.975, "samples": st["samples"], "m_hat": st["mass_kg"], "ci95": st["ci95_kg"],
                          "loop_ms_mean": st["loop_ms_mean"], "loop_ms_max": st["loop_ms_max"],
                          "period_ms": 25.0})
    assert f"{st['mass_kg']:6.2f} kg" in line and "/ 25 ms" in line and "120 samples" in line


# ---------------------------------------------------------------------------- faults


def _fault_run(rig, codec, live_config, channel, listener_factory, fault=None, live_bus=None):
    lst = listener_factory(channel)
    run = run_emulated(rig, short_scenario(2.0), make_controller("pid", rig), live_config, codec,
                       faults=[fault] if fault else [], channel=channel, live_bus=live_bus)
    frames = lst.close()
    return run, [codec.decode_command(bytes(m.data)) for m in frames
                 if not m.is_error_frame and codec.is_command(m.arbitration_id)]


@pytest.mark.parametrize("kind, reason", [
    ("bad_length", "malformed frame: frame Pressures1 (0x110) has 7 bytes, the DBC says 8"),
    ("angle_range", "angle q1 (j1) = 2.0000 rad is outside"),
    ("error_frame", "bus error: error frame received"),
])
def test_fault_in_a_frame_stops_with_zero_volt_in_the_same_period(rig, codec, live_config, channel,
                                                                   listener_factory, kind, reason):
    run, cmds = _fault_run(rig, codec, live_config, channel, listener_factory, Fault(kind, 0.5))
    st = run.live.stats
    assert st["fault"] and reason in st["stop_reason"] and st["valves_zeroed"] is True, st
    # periods 0..19 were answered, period 20 (t = 0.5 s) brought the fault: its answer is 0 V
    assert len(cmds) == 21 and st["samples"] <= 21
    np.testing.assert_array_equal(cmds[-1], np.zeros(4))
    assert np.any(np.abs(np.array(cmds[:-1])) > 0.01)  # the controller was really driving
    np.testing.assert_array_equal(run.emulator.u[-1], np.zeros(4))  # and the rig applied 0 V


def test_silent_rig_trips_the_watchdog_and_zeroes_the_valves(rig, codec, live_config, channel, listener_factory):
    run, cmds = _fault_run(rig, codec, live_config, channel, listener_factory, Fault("silence", 0.5))
    st = run.live.stats
    assert st["fault"] and st["stop_reason"].startswith("watchdog: no complete sensor sample"), st
    assert st["samples"] == 20 and len(cmds) == 21
    np.testing.assert_array_equal(cmds[-1], np.zeros(4))
    np.testing.assert_array_equal(run.emulator.u[-1], np.zeros(4))


class RecvFailsBus(VirtualBus):
    """A virtual bus whose receive raises CanOperationError after a number of frames."""

    fail_after = 100

    def _recv_internal(self, timeout):
        self.calls = getattr(self, "calls", 0) + 1
        if self.calls > self.fail_after:
            raise can.CanOperationError("controller went bus-off")
        return super()._recv_internal(timeout)


def test_bus_exception_stops_with_zero_volt(rig, codec, live_config, channel, listener_factory):
    bus = RecvFailsBus(channel=channel)
    try:
        run, cmds = _fault_run(rig, codec, live_config, channel, listener_factory, live_bus=bus)
    finally:
        bus.shutdown()
    st = run.live.stats
    assert st["fault"] and st["stop_reason"] == "bus error: controller went bus-off"
    assert st["samples"] >= 1
    np.testing.assert_array_equal(cmds[-1], np.zeros(4))
    assert len(cmds) == st["samples"] + 1


class SendFailsBus(VirtualBus):
    """A virtual bus whose send raises after a number of frames (a transceiver that died)."""

    def send(self, msg, timeout=None):
        self.sent = getattr(self, "sent", 0) + 1
        if self.sent > 15:
            raise can.CanOperationError("no ACK")
        return super().send(msg, timeout)


def test_send_failure_stops_and_says_the_zero_command_could_not_go_out(rig, codec, live_config, channel,
                                                                        listener_factory):
    bus = SendFailsBus(channel=channel)
    try:
        run, cmds = _fault_run(rig, codec, live_config, channel, listener_factory, live_bus=bus)
    finally:
        bus.shutdown()
    st = run.live.stats
    assert st["fault"]
    assert st["stop_reason"] == "bus error on send: no ACK; could not send the 0 V command: no ACK"
    assert len(cmds) == 15 and st["samples"] == 16  # the 16th sample's command never left
    assert st["valves_zeroed"] is False


def test_period_overrun_stops_with_zero_volt(rig, codec, live_config, channel, listener_factory):
    """A controller step that takes 1.2 periods trips the overrun check.  The loop runs in real-time
    mode on a clock the test drives (1 ms per step), so machine load cannot change the outcome."""
    clock = {"t": 0.0}

    class SlowPid:
        name = "slow-pid"

        def __init__(self):
            self.inner = make_controller("pid", rig)
            self.k = 0

        def reset(self):
            self.inner.reset()

        def step(self, sample):
            self.k += 1
            clock["t"] += 1.2 * rig.sample_time if self.k == 10 else 1e-3
            return self.inner.step(sample)

        def diagnostics(self):
            return {}

    lst = listener_factory(channel)
    live_bus, emu_bus = open_bus("virtual", channel), open_bus("virtual", channel)
    from hydrolog.live.emulator import RigEmulator
    import threading

    emu = RigEmulator.from_scenario(emu_bus, codec, rig, short_scenario(1.0), lockstep=True, command_timeout=1.0)
    th = threading.Thread(target=emu.run, args=(1.0,), daemon=True)
    loop = LiveLoop(live_bus, codec, rig, SlowPid(), live_config, lockstep=False, clock=lambda: clock["t"])
    th.start()
    res = loop.run(max_samples=40)
    th.join(5.0)
    live_bus.shutdown(), emu_bus.shutdown()
    cmds = lst.commands(codec) if lst.close() is not None else []
    assert res.stats["fault"] and res.stats["stop_reason"].startswith("period overrun")
    assert res.stats["samples"] == 10 and len(cmds) == 11
    np.testing.assert_array_equal(cmds[-1], np.zeros(4))


def test_nothing_is_sent_before_the_first_complete_sample(rig, codec, live_config, channel, listener_factory):
    """Only the angle frames arrive: no sample ever completes, the watchdog trips, not one frame is sent."""
    lst = listener_factory(channel)
    live_bus, rig_bus = open_bus("virtual", channel), open_bus("virtual", channel)
    ang = [(f, d) for f, d in codec.encode_sensors({"q1": 0.1, "q2": 0.2, "q3": -0.5, "q4": 0.0})
           if codec.message_name(f).startswith("JointAngles")]
    for f, d in ang:
        rig_bus.send(can.Message(arbitration_id=f, data=d, is_extended_id=False))
    import dataclasses

    cfg = dataclasses.replace(live_config, safety=dataclasses.replace(live_config.safety, startup_timeout=0.3))
    res = LiveLoop(live_bus, codec, rig, make_controller("pid", rig), cfg).run()
    live_bus.shutdown(), rig_bus.shutdown()
    frames = lst.close()
    assert res.stats["fault"] and res.stats["stop_reason"] == "watchdog: no complete sensor sample within 0.3 s of the start"
    assert res.stats["frames_sent"] == 0 and res.stats["samples"] == 0 and res.stats["valves_zeroed"] is None
    assert len(frames) == len(ang)  # the listener heard the rig's frames and nothing else


def test_observe_only_sends_no_frame_at_all(rig, codec, live_config, channel, listener_factory):
    """Observing runs in real time (the rig does not wait for anyone): the watchdog gets 1 s here,
    so that a loaded test machine cannot trip it."""
    import dataclasses

    cfg = dataclasses.replace(live_config, safety=dataclasses.replace(live_config.safety, watchdog_periods=40))
    lst = listener_factory(channel)
    run = run_emulated(rig, short_scenario(1.0), None, cfg, codec, observe_only=True, channel=channel)
    frames = lst.close()
    st = run.live.stats
    assert not st["fault"] and st["frames_sent"] == 0 and st["samples"] == 40
    assert len(frames) == run.emulator.stats["frames_sent"]  # every frame on the bus is the rig's
    assert not any(codec.is_command(m.arbitration_id) for m in frames)
    assert np.isfinite(run.live.to_frame()["m_hat"].to_numpy()).all()


def test_live_loop_needs_a_controller_unless_observing(rig, codec, live_config):
    with pytest.raises(LiveError, match="needs a controller"):
        LiveLoop(None, codec, rig, None, live_config)


def test_observer_records_the_commands_another_controller_sends(rig, codec, live_config, channel):
    """Observe-only beside a running controller (the way to try hydrolog on a working rig): the
    observer's u columns are the command frames it heard, period by period; it sends nothing."""
    import dataclasses
    import threading

    from hydrolog.live.emulator import RigEmulator

    relaxed = dataclasses.replace(live_config, safety=dataclasses.replace(live_config.safety, watchdog_periods=40))
    buses = [open_bus("virtual", channel) for _ in range(3)]
    try:
        emu = RigEmulator.from_scenario(buses[0], codec, rig, short_scenario(1.0), lockstep=True,
                                        command_timeout=1.0)
        driver = LiveLoop(buses[1], codec, rig, make_controller("pid", rig), live_config, lockstep=True)
        observer = LiveLoop(buses[2], codec, rig, None, relaxed, observe_only=True)
        box = {}
        ths = [threading.Thread(target=lambda: box.setdefault("emu", emu.run(1.0)), daemon=True),
               threading.Thread(target=lambda: box.setdefault("drv", driver.run(max_samples=40)), daemon=True)]
        for th in ths:
            th.start()
        obs = observer.run(max_samples=40)
        for th in ths:
            th.join(5.0)
    finally:
        for b in buses:
            b.shutdown()
    assert obs.stats["frames_sent"] == 0 and obs.stats["samples"] == 40
    sent = box["drv"].to_frame()[[f"usent{i}" for i in range(1, 5)]].to_numpy()
    heard = obs.to_frame()[[f"u{i}" for i in range(1, 5)]].to_numpy()
    np.testing.assert_array_equal(heard[:-1], sent[:-1])  # the last command may come after the end
    np.testing.assert_array_equal(obs.to_frame()[["q1", "pa1"]].to_numpy(),
                                  box["drv"].to_frame()[["q1", "pa1"]].to_numpy())


def test_rate_limit_holds_on_the_bus_and_the_record_keeps_both_commands(rig, codec, live_config):
    import dataclasses

    cfg = dataclasses.replace(live_config, safety=dataclasses.replace(live_config.safety, rate_limit=4.0))
    run = run_emulated(rig, short_scenario(1.0), make_controller("pid", rig), cfg, codec)
    f = run.live.to_frame()
    sent = f[[f"usent{i}" for i in range(1, 5)]].to_numpy()
    cmd = f[[f"u{i}" for i in range(1, 5)]].to_numpy()
    steps = np.abs(np.diff(np.vstack([np.zeros(4), sent]), axis=0))
    assert np.max(steps) <= 4.0 * rig.sample_time + 1e-3  # 0.1 V per period, plus the DBC's 1 mV
    assert np.max(np.abs(cmd - sent)) > 0.5  # the controller asked for more than it got
    np.testing.assert_array_equal(run.emulator.u, sent)
