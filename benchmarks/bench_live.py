"""Per-sample cost of the live loop (decode + step + encode) against the rig's 25 ms period.

    nice python benchmarks/bench_live.py [--seconds 30] [--controllers pid,diarc] [--bus] [--realtime 10] [--watchdog 3]

1. Frames: a simulated run of paper_p2p (hydrolog.sim.simulate, the lab's rig) is encoded
   into the rig's CAN frames with the DBC (recipes/dbc/lab4dof.dbc), once, outside the timing.
2. Timed per sample, exactly what live mode does between the last frame of a period and the
   command on the bus: the DBC decode of every sensor frame (docs/live.md, "The DBC path"), sample assembly, range checks,
   controller.step (and the estimator: DIARC's own, or a PayloadEstimator beside PID), the
   rate limiter, the encode of the command frame.  perf_counter around each sample.
3. ``--bus``: the whole thing on python-can's virtual bus against the rig emulator in
   lock-step (frames really sent and received, the plant simulated in the same process),
   reported as log seconds per wall second.
4. ``--realtime S``: the same with the emulator paced at the rig's 25 ms and the live loop in
   real-time mode (watchdog of 4 periods and the overrun check armed): does it hold on this
   machine?

Prints mean, median, p99 and max in ms, and the share of the 25 ms period, of the wall clock
and of the thread's CPU time per sample (less sensitive to a shared machine's load).
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def frames_of(log, codec):
    """Per sample, the list of (frame_id, payload) the rig would send."""
    f = log.frame
    out = []
    cols = [c for c in codec.channels if c in f.columns]
    arr = f[cols].to_numpy()
    for row in arr:
        out.append(codec.encode_sensors(dict(zip(cols, row))))
    return out


def time_loop(rig, codec, config, controller_name, frames, observe_only=False):
    from hydrolog.control import make_controller
    from hydrolog.live.adapter import SampleAssembler
    from hydrolog.live.loop import estimator_for, live_step
    from hydrolog.live.safety import Safety

    ctrl = None if observe_only else make_controller(controller_name, rig)
    if ctrl is not None:
        ctrl.reset()
    est, inside = estimator_for(ctrl, rig, observe_only)
    if est is not None and not inside:
        est.reset()
    for obj in (ctrl, None if inside else est):  # numba's cache loaded before the timing, as live mode does
        if callable(getattr(obj, "warm_up", None)):
            obj.warm_up()
    safety = Safety(rig, config.safety)
    asm = SampleAssembler(codec, rig.sample_time, require_reference=not observe_only)
    cost = np.empty(len(frames))
    cpu = np.empty(len(frames))
    for k, period in enumerate(frames):
        t0 = time.perf_counter()
        c0 = time.thread_time()
        sample = None
        for fid, data in period:
            sample = asm.push(fid, codec.decode(fid, data)) or sample
        why, u_cmd, u_send = live_step(sample, ctrl, est, safety, observe_only=observe_only,
                                       estimator_in_controller=inside)
        if u_send is not None:
            codec.encode_command(u_send)
        cost[k] = time.perf_counter() - t0
        cpu[k] = time.thread_time() - c0
        if why is not None:
            raise SystemExit(f"sample {k} stopped the loop: {why}")
    return cost, cpu


def report(name, cost, period):
    ms = cost * 1e3
    print(f"{name:14s} n={len(ms):6d}  mean {ms.mean():6.3f} ms  median {np.median(ms):6.3f}  "
          f"p99 {np.percentile(ms, 99):6.3f}  max {ms.max():6.3f}  "
          f"= {100 * ms.mean() / (period * 1e3):5.1f} % of the {period * 1e3:.0f} ms period (mean), "
          f"{100 * np.percentile(ms, 99) / (period * 1e3):5.1f} % (p99)")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="seconds of paper_p2p to replay")
    ap.add_argument("--controllers", default="pid,diarc", help="comma-separated controller names")
    ap.add_argument("--bus", action="store_true", help="also run on the virtual bus against the emulator")
    ap.add_argument("--watchdog", type=int, default=0,
                    help="also measure, N times, how long after the rig falls silent the 0 V frame goes out")
    ap.add_argument("--realtime", type=float, default=0.0,
                    help="also run this many seconds in real time (emulator paced at 25 ms, overrun check on)")
    args = ap.parse_args()

    from hydrolog.live.adapter import CanCodec
    from hydrolog.live.config import dbc_path, load_live_config
    from hydrolog.rig import load_rig
    from hydrolog.sim import load_scenario, simulate

    rig = load_rig("lab4dof")
    config = load_live_config()
    codec = CanCodec.from_dbc(dbc_path(config.dbc))
    t0 = time.perf_counter()
    log = simulate(load_scenario("paper_p2p"), rig=rig, controller="pid", load_mass=5.0, duration=args.seconds)
    print(f"simulated {args.seconds:g} s of paper_p2p with 5 kg in {time.perf_counter() - t0:.1f} s")
    frames = frames_of(log, codec)
    print(f"{len(frames)} samples x {len(frames[0])} sensor frames each, DBC {codec.source}")

    # decode + assemble alone
    from hydrolog.live.adapter import SampleAssembler

    asm = SampleAssembler(codec, rig.sample_time)
    dec = np.empty(len(frames))
    for k, period in enumerate(frames):
        t1 = time.perf_counter()
        for fid, data in period:
            asm.push(fid, codec.decode(fid, data))
        dec[k] = time.perf_counter() - t1
    report("decode only", dec, rig.sample_time)
    enc = np.empty(len(frames))
    for k in range(len(frames)):
        t1 = time.perf_counter()
        codec.encode_command(np.full(4, 1.234))
        enc[k] = time.perf_counter() - t1
    report("encode only", enc, rig.sample_time)
    # wall clock per sample, and the thread's CPU time (what one unshared core would take: on a
    # loaded machine the wall figure's tail is the scheduler's, not the code's)
    import os

    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    for name in [None] + args.controllers.split(","):
        wall, cpu = time_loop(rig, codec, config, name, frames, observe_only=name is None)
        report(name or "observe-only", wall, rig.sample_time)
        report(f"{name or 'observe-only'} CPU", cpu, rig.sample_time)

    if args.bus:
        from hydrolog.control import make_controller
        from hydrolog.live.session import run_emulated

        for name in args.controllers.split(","):
            run = run_emulated(rig, load_scenario("paper_p2p"), make_controller(name, rig), config, codec,
                               duration=args.seconds, load_mass=5.0)
            st = run.live.stats
            print(f"virtual bus, lock-step, {name}: {st['log_s']:.1f} s of log in {st['wall_s']:.1f} s wall "
                  f"= {st['realtime_factor']:.2f}x real time (plant simulated in the same process); "
                  f"loop {st['loop_ms_mean']:.2f} ms mean, {st['loop_ms_p99']:.2f} p99, "
                  f"stop: {st['stop_reason']}")


    if args.realtime > 0:
        from hydrolog.control import make_controller
        from hydrolog.live.session import run_emulated

        for name in args.controllers.split(","):
            run = run_emulated(rig, load_scenario("paper_p2p"), make_controller(name, rig), config, codec,
                               duration=args.realtime, load_mass=5.0, lockstep=False)
            st, es = run.live.stats, run.emulator.stats
            print(f"virtual bus, real time, {name}: {st['samples']} samples in {st['wall_s']:.1f} s wall, "
                  f"loop {st['loop_ms_mean']:.2f} ms mean, {st['loop_ms_p99']:.2f} p99, "
                  f"{st['loop_ms_max']:.2f} max; emulator late periods {es['late_periods']}; "
                  f"stop: {st['stop_reason']}")

    for _ in range(args.watchdog):
        watchdog_latency(rig, codec, config)


def watchdog_latency(rig, codec, config):
    """Real time, DIARC, the emulator falls silent at 2 s: a listener's timestamps give the delay
    from the last sensor frame to the 0 V frame (deadline: watchdog_periods periods after the last
    complete sample, then at most half a period to notice)."""
    import uuid

    import can

    from hydrolog.control import make_controller
    from hydrolog.live.emulator import Fault
    from hydrolog.live.session import run_emulated
    from hydrolog.sim import load_scenario

    ch = f"bench-wd-{uuid.uuid4().hex[:8]}"
    lst = can.Bus(interface="virtual", channel=ch)
    run = run_emulated(rig, load_scenario("paper_p2p"), make_controller("diarc", rig), config, codec,
                       duration=3.0, lockstep=False, faults=[Fault("silence", 2.0)], channel=ch)
    frames = []
    while (m := lst.recv(0.0)) is not None:
        frames.append(m)
    lst.shutdown()
    last_sensor = max(m.timestamp for m in frames if m.arbitration_id in codec.sensor_ids)
    zero = [m for m in frames if codec.is_command(m.arbitration_id)][-1]
    wd = config.safety.watchdog_periods * rig.sample_time
    print(f"watchdog, real time: {run.live.stats['stop_reason']}; last frame sent "
          f"{codec.decode_command(bytes(zero.data)).tolist()} V, {1e3 * (zero.timestamp - last_sensor):.1f} ms "
          f"after the last sensor frame (watchdog {wd * 1e3:.0f} ms)")


if __name__ == "__main__":
    main()
