"""The rig emulator is the simulator's plant on a bus: same physical rig, same noise stream,
same zero-order hold; only the DBC's scaling separates a live run from `simulate`."""

import numpy as np
import pytest

from hydrolog.control import make_controller
from hydrolog.errors import ConfigError
from hydrolog.live.emulator import Fault
from hydrolog.live.session import run_emulated

from .conftest import short_scenario


def test_lockstep_live_run_follows_simulate_up_to_can_scaling(rig, codec, live_config):
    from hydrolog.sim import simulate

    sc = short_scenario(1.0)
    log = simulate(sc, rig=rig, controller="pid", duration=1.0)
    run = run_emulated(rig, sc, make_controller("pid", rig), live_config, codec)
    live = run.live.to_frame()
    cols = lambda k: [f"{k}{i}" for i in range(1, 5)]  # noqa: E731
    sim = log.frame.iloc[: len(live)]
    # first sample: the same reading, up to the DBC step (angles 1e-6 rad, pressures 1 Pa)
    assert np.max(np.abs(sim[cols("q")].to_numpy()[0] - live[cols("q")].to_numpy()[0])) <= 0.5e-6 + 1e-12
    assert np.max(np.abs(sim[cols("pa")].to_numpy()[0] - live[cols("pa")].to_numpy()[0])) <= 0.5 + 1e-9
    np.testing.assert_allclose(live[cols("qref")].to_numpy(), sim[cols("qref")].to_numpy(), rtol=0, atol=0.5e-6)
    assert np.max(np.abs(sim[cols("u")].to_numpy()[0] - live[cols("u")].to_numpy()[0])) <= 1e-3
    # over the second the two runs drift apart by sensor-step flips only: angles within one
    # angle-sensor step (2 pi / 2^14 = 0.38 mrad; a one-period delay in the hold moves them by
    # 3.8 mrad here, measured), commands within 0.1 V (a flip through the PID's derivative)
    lsb = 2 * np.pi / 2**rig.sensors.angle_bits
    assert np.max(np.abs(sim[cols("q")].to_numpy() - live[cols("q")].to_numpy())) <= lsb + 1e-6
    assert np.max(np.abs(sim[cols("u")].to_numpy() - live[cols("u")].to_numpy())) <= 0.1
    np.testing.assert_array_equal(run.emulator.m_true, sim["m_true"].to_numpy())


def test_fault_text_parses_and_bad_ones_are_named():
    assert Fault.parse("silence@1.5") == Fault("silence", 1.5)
    assert Fault.parse("error_frame") == Fault("error_frame", 0.0)
    with pytest.raises(ConfigError, match="unknown kind 'fire'"):
        Fault.parse("fire@1")
    with pytest.raises(ConfigError, match="is not KIND@SECONDS"):
        Fault.parse("silence@soon")
    with pytest.raises(ConfigError, match="must be >= 0 s"):
        Fault.parse("silence@-1")


def test_scenario_leaving_the_joint_range_is_refused(rig, codec):
    from hydrolog.live.emulator import RigEmulator
    from hydrolog.sim.scenario import scenario_from_dict

    sc = scenario_from_dict({"name": "bad", "description": "", "duration": 1.0, "load_schedule": [[0.0, 0.0]],
                             "trajectory": {"waypoints_deg": [[0, 20, -60, 10], [120, 20, -60, 10]],
                                            "move_time": 0.5, "dwell": 0.2}}, "bad.toml")
    with pytest.raises(ConfigError, match="leaves joint j1's range"):
        RigEmulator.from_scenario(None, codec, rig, sc)


def test_lockstep_in_the_loops_thread_equals_the_emulator_in_its_own_thread(rig, codec, live_config, channel):
    """run_emulated steps the lock-step emulator from the loop's receive (one thread); a
    RigEmulator.run in a thread of its own, against the same loop, gives the same record to
    the bit (the pacing changes, the periods do not)."""
    import threading

    from hydrolog.live.loop import LiveLoop
    from hydrolog.live.session import open_bus
    from hydrolog.live.emulator import RigEmulator

    sc = short_scenario(1.0)
    one = run_emulated(rig, sc, make_controller("diarc", rig), live_config, codec)
    live_bus, emu_bus = open_bus("virtual", channel), open_bus("virtual", channel)
    try:
        emu = RigEmulator.from_scenario(emu_bus, codec, rig, sc, lockstep=True)
        loop = LiveLoop(live_bus, codec, rig, make_controller("diarc", rig), live_config, lockstep=True)
        box = {}
        th = threading.Thread(target=lambda: box.setdefault("emu", emu.run(1.0)), daemon=True)
        th.start()
        emu.ready.wait(10.0)
        two = loop.run(max_samples=40)
        th.join(10.0)
    finally:
        live_bus.shutdown(), emu_bus.shutdown()
    keep = [c for c in one.live.columns if c != "loop_ms"]
    a, b = one.live.to_frame()[keep].to_numpy(), two.to_frame()[keep].to_numpy()
    np.testing.assert_array_equal(a, b)
    for name in ("t", "u", "m_true", "q"):
        np.testing.assert_array_equal(getattr(one.emulator, name), getattr(box["emu"], name))
    assert one.emulator.stats["stop_reason"] == box["emu"].stats["stop_reason"] == "done"
    assert one.emulator.stats["commands_received"] == 40


def test_emulator_failure_in_the_loops_thread_zeroes_the_valves_and_is_named(rig, codec, live_config, channel,
                                                                            listener_factory, monkeypatch):
    from hydrolog.errors import LiveError
    from hydrolog.live.emulator import RigEmulator

    calls = {"n": 0}
    step = RigEmulator._apply

    def failing(self, u):
        calls["n"] += 1
        if calls["n"] > 5:
            raise FloatingPointError("plant diverged")
        step(self, u)

    monkeypatch.setattr(RigEmulator, "_apply", failing)
    lst = listener_factory(channel)
    with pytest.raises(LiveError, match="rig emulator failed: plant diverged"):
        run_emulated(rig, short_scenario(1.0), make_controller("pid", rig), live_config, codec, channel=channel)
    frames = [m for m in lst.close() if codec.is_command(m.arbitration_id)]
    np.testing.assert_array_equal(codec.decode_command(bytes(frames[-1].data)), np.zeros(4))
    assert len(frames) == 7  # six answered periods, then 0 V
