"""The hardware layer against the firmware emulator: real pty / TCP, real pyserial, real processes.

The emulators run free-running (a period ends when its command arrives) so a
minute of rig time takes seconds; the physics and the quantisation are the
board's, only the clock is not a wall clock.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from hardware import BoardRig
from hardware.emulator import EmulatorProcess
from sim import ControllerSpec, SessionConfig, Waveform
from sim.rigs.fractional.batch import COLUMNS

#: This machine is shared by several test runs: a stall of the test host for tens of ms is not what these
#: tests are about, so they declare a 1 s board watchdog and a 0.5 s silence limit (the defaults are 50 ms
#: and 100 ms: test_link.py checks the board's watchdog at 100 and 200 ms, with the commands stopped on purpose).
TOLERANT = {"watchdog_ms": 1000, "link_timeout_s": 0.5}


def speed_step(setpoint_rad_s: float = 6.0, **controller) -> SessionConfig:
    """The paper's PID (12/4/4) on the tachometer, a velocity step at t = 0, no load."""
    return SessionConfig(controller=ControllerSpec(kind="pid", **controller),
                         reference=Waveform.constant(setpoint_rad_s))


def collect(rig: BoardRig, n_rows: int, timeout_s: float = 30.0) -> np.ndarray:
    """advance() until ``n_rows`` rows came (or the rig faulted, or the time ran out): (m, len(COLUMNS))."""
    parts = []
    got = 0
    deadline = time.monotonic() + timeout_s
    while got < n_rows and time.monotonic() < deadline:
        rows = rig.advance(n_rows - got)
        assert rows.shape[0] == 1 and rows.shape[2] == len(COLUMNS)
        parts.append(rows[0])
        got += rows.shape[1]
        if rig.faulted()[0]:
            break
        time.sleep(0.005)
    return np.concatenate(parts) if parts else np.empty((0, len(COLUMNS)))


def wait_for(predicate, timeout_s: float = 5.0, every_s: float = 0.01) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(every_s)
    return bool(predicate())


@pytest.fixture(scope="module", params=["pty", "tcp"])
def any_emulator(request):
    """A free-running emulator on each transport."""
    with EmulatorProcess(request.param, seed=3, free_running=True) as emulator:
        yield emulator


@pytest.fixture(scope="module")
def emulator():
    """A free-running emulator on a pty: the path a USB serial board would have."""
    with EmulatorProcess("pty", seed=5, free_running=True) as emulator:
        yield emulator
