"""Fixtures of the live-mode tests: the DBC codec, short scenarios, a bus listener."""

import threading
import uuid

import pytest


@pytest.fixture(scope="session")
def codec(rig):
    from hydrolog.live.adapter import CanCodec
    from hydrolog.live.config import dbc_path

    return CanCodec.from_dbc(dbc_path("lab4dof"), n=rig.n)


@pytest.fixture(scope="session")
def live_config():
    from hydrolog.live.config import load_live_config

    return load_live_config()


def short_scenario(duration=3.0, schedule=((0.0, 2.5),)):
    """A few seconds of P2P motion (two waypoints inside every joint's range)."""
    from hydrolog.sim.scenario import scenario_from_dict

    return scenario_from_dict({
        "name": "live_test", "description": "short P2P for live-mode tests", "duration": duration,
        "load_schedule": [list(p) for p in schedule],
        "trajectory": {"waypoints_deg": [[0, 20, -60, 10], [20, 40, -40, -10]], "move_time": 1.2,
                       "dwell": 0.3, "cyclic": True},
    }, "live_test")


@pytest.fixture
def scenario():
    return short_scenario()


@pytest.fixture
def channel():
    return f"test-{uuid.uuid4().hex[:10]}"


class Listener:
    """A third node on a virtual channel that keeps every frame it hears."""

    def __init__(self, channel):
        import can

        self.bus = can.Bus(interface="virtual", channel=channel)
        self.frames = []
        self._stop = threading.Event()
        self._th = threading.Thread(target=self._run, daemon=True)
        self._th.start()

    def _run(self):
        while not self._stop.is_set():
            msg = self.bus.recv(timeout=0.05)
            if msg is not None:
                self.frames.append(msg)

    def close(self):
        self._stop.set()
        self._th.join(2.0)
        while True:  # drain what is left
            msg = self.bus.recv(timeout=0.0)
            if msg is None:
                break
            self.frames.append(msg)
        self.bus.shutdown()
        return self.frames

    def commands(self, codec):
        return [codec.decode_command(bytes(m.data)) for m in self.frames
                if not m.is_error_frame and codec.is_command(m.arbitration_id)]


@pytest.fixture
def listener_factory():
    made = []

    def make(channel):
        lst = Listener(channel)
        made.append(lst)
        return lst

    yield make
    for lst in made:
        if not lst._stop.is_set():
            lst.close()
