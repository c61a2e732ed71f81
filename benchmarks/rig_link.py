"""The hardware path's cost and timing, against a simulated session in the same run.

- ``protocol``: sensor + command frames encoded and decoded per second in one
  process (COBS, CRC-16, struct): the stack's own ceiling.
- ``lockstep``: closed-loop periods per second through everything — BoardRig's
  real-time process, pyserial, the pty, the free-running emulator (a period
  ends when its command arrives) — PID on the paper's rig, 20 000 periods.
- ``realtime_1khz``: the emulator on its own 1 kHz clock, 10 s of PID; the
  loop's jitter (|frame interval − 1 ms|) and latency (frame in → command
  out) p50/p99, missed deadlines, with normal scheduling for the loop and the
  emulator, then with SCHED_FIFO priority 10 for both (connect()'s default,
  when the host allows it). The server process calls ``advance`` every 25 ms
  as the live scheduler does.
- ``cpu``: the share of one core a hardware session costs the server (its
  real-time process plus the advance calls; the emulator stands in for the
  board's microcontroller and is reported apart) against one simulated session
  stepped by FractionalBatch in 25 ms ticks, and their ratio.

Prints one JSON object. Run: ``.venv/bin/python benchmarks/rig_link.py`` (about 40 s).
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.procstat import proc_cpu_s  # noqa: E402
from hardware import connect  # noqa: E402
from hardware import protocol as P  # noqa: E402
from hardware.emulator import EmulatorProcess  # noqa: E402
from sim import ControllerSpec, SessionConfig, Waveform  # noqa: E402
from sim.rigs.fractional.batch import FractionalBatch  # noqa: E402

TICK_S = 0.025  # app.settings' default scheduler tick
REALTIME_S = 10.0
LOCKSTEP_PERIODS = 20_000


def config() -> SessionConfig:
    return SessionConfig(controller=ControllerSpec(kind="pid"), reference=Waveform.constant(6.0))


def protocol_rate(n: int = 100_000) -> dict:
    sensor = P.Sensor(123, 456, -789, 1000, -20, 2047, 0, P.ST_RUNNING)
    command = P.Command(123, 2047, 100)
    t0 = time.perf_counter()
    for _ in range(n):
        P.decode(P.encode(sensor)[:-1])
        P.decode(P.encode(command)[:-1])
    wall = time.perf_counter() - t0
    return {"frame_pairs_per_s": n / wall, "us_per_sensor_plus_command": wall / n * 1e6}


def lockstep() -> dict:
    with EmulatorProcess("pty", seed=1, free_running=True) as emulator, \
            connect(emulator.address, config(), watchdog_ms=1000, link_timeout_s=0.5) as rig:
        got, t0 = 0, time.perf_counter()
        while got < LOCKSTEP_PERIODS:
            got += rig.advance(0).shape[1]
            time.sleep(0.005)
        wall = time.perf_counter() - t0
        timing = rig.timing()
    return {"periods": got, "wall_s": wall, "frames_per_s": got / wall,
            "times_real_time_at_1khz": got / wall / 1000.0, "latency_p50_s": timing.latency_p50_s,
            "latency_p99_s": timing.latency_p99_s}


def realtime(rt_priority: int) -> dict:
    """``rt_priority`` for the loop and the emulator's clock alike (0: both SCHED_OTHER)."""
    with EmulatorProcess("pty", seed=2, free_running=False, rt_priority=rt_priority) as emulator, \
            connect(emulator.address, config(), rt_priority=rt_priority) as rig:
        loop_pid = rig._process.pid
        time.sleep(0.5)  # settle, then measure a fresh run
        rig.reset(0)
        time.sleep(0.05)
        rig.advance(0)
        cpu_loop0, cpu_emu0, cpu_self0 = proc_cpu_s(loop_pid), proc_cpu_s(emulator.process.pid), time.process_time()
        t0 = time.monotonic()
        rows = 0
        next_tick = t0
        while (now := time.monotonic()) - t0 < REALTIME_S:
            rows += rig.advance(int(TICK_S * 1000)).shape[1]
            next_tick += TICK_S
            time.sleep(max(next_tick - time.monotonic(), 0.0))
        wall = now - t0
        cpu_loop = proc_cpu_s(loop_pid) - cpu_loop0
        cpu_emu = proc_cpu_s(emulator.process.pid) - cpu_emu0
        cpu_self = time.process_time() - cpu_self0
        status = rig.status()
        scheduler = os.sched_getscheduler(loop_pid)
    t = status.timing
    return {"rt_priority": rt_priority, "scheduler": {os.SCHED_OTHER: "SCHED_OTHER", os.SCHED_FIFO: "SCHED_FIFO"}.get(
                scheduler, str(scheduler)),
            "wall_s": wall, "rows": rows, "rows_per_s": rows / wall, "fault": status.fault,
            "jitter_p50_s": t.jitter_p50_s, "jitter_p99_s": t.jitter_p99_s, "latency_p50_s": t.latency_p50_s,
            "latency_p99_s": t.latency_p99_s, "missed_deadlines": t.missed_deadlines, "lost_frames": t.lost_frames,
            "cpu_share": {"realtime_process": cpu_loop / wall, "advance_calls_in_server": cpu_self / wall,
                          "server_total": (cpu_loop + cpu_self) / wall, "emulator_board": cpu_emu / wall}}


def simulated_cpu_share() -> dict:
    batch = FractionalBatch([config()], np.random.default_rng(0))
    batch.advance(25)  # compiled / loaded
    steps = int(TICK_S * 1000)
    ticks = int(REALTIME_S / TICK_S)
    c0 = time.process_time()
    for _ in range(ticks):
        batch.advance(steps)
    cpu = time.process_time() - c0
    return {"ticks": ticks, "steps_per_tick": steps, "cpu_s": cpu, "cpu_share": cpu / REALTIME_S}


def main() -> None:
    proto = protocol_rate()
    lock = lockstep()
    normal = realtime(0)
    fifo = realtime(10)  # connect()'s default for a board with its own clock
    sim = simulated_cpu_share()
    # The share of a run that went the whole way (a run the board's watchdog stopped idled after it).
    measured = fifo if fifo["fault"] is None or normal["fault"] is not None else normal
    hw_share = measured["cpu_share"]["server_total"]
    print(json.dumps({
        "benchmark": "rig_link",
        "machine": {"cpu": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
                    "python": platform.python_version(), "load_average_1min": os.getloadavg()[0]},
        "workload": "fractional rig, PID 12/4/4 on the tach, 6 rad/s setpoint, 1 ms period, emulator on a pty",
        "protocol": proto,
        "lockstep": lock,
        "realtime_1khz": normal,
        "realtime_1khz_sched_fifo": fifo,
        "simulated_session": sim,
        "ratios": {"hardware_over_simulated_cpu_share": hw_share / sim["cpu_share"],
                   "hardware_cpu_share_from": measured["scheduler"],
                   "lockstep_frames_over_protocol_ceiling": lock["frames_per_s"] / proto["frame_pairs_per_s"]},
    }, indent=2))


if __name__ == "__main__":
    main()
