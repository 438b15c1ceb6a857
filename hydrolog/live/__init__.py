"""Live mode: the same core on the rig's CAN bus (python-can, cantools), safely.

adapter (frames <-> Sample via the DBC), loop (the step loop, safety, recording), watchdog,
safety, emulator (the simulated plant speaking the DBC), session (bus, codec, runs).
"""

from hydrolog.live.adapter import CanCodec, SampleAssembler, assemble_sample
from hydrolog.live.config import LiveConfig, load_live_config
from hydrolog.live.loop import LiveLoop, LiveResult, live_step

__all__ = ["CanCodec", "LiveConfig", "LiveLoop", "LiveResult", "SampleAssembler", "assemble_sample",
           "live_step", "load_live_config"]
