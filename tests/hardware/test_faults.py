"""Every fault of the link ends in a clear message, a safe rig and the rows kept; reconnecting resumes."""

from __future__ import annotations

import os

import numpy as np
import pytest

from hardware import LinkError, connect
from hardware.emulator import EmulatorProcess
from sim.rigs.fractional.batch import COLUMNS

from .conftest import TOLERANT, collect, speed_step, wait_for

T = COLUMNS.index("t")


@pytest.fixture(scope="module")
def board():
    with EmulatorProcess("pty", seed=8, free_running=True) as emulator:
        yield emulator


def run_into(board, inject, message: str):
    """Run a loop, inject the fault, check the message, safety and rows; clear it and reconnect."""
    rig = connect(board.address, speed_step(4.0), **TOLERANT)
    try:
        before = collect(rig, 500)
        assert len(before) >= 500 and not rig.faulted()[0]
        clear = inject()
        assert wait_for(lambda: bool(rig.faulted()[0]), 5.0), "no fault"
        status = rig.status()
        assert status.link == "faulted" and message in status.fault, status.fault
        # Safe: the server told the board to stop, or the board stopped itself.
        assert wait_for(lambda: board.outputs()["motor_v"] == 0.0, 3.0)
        assert board.outputs()["brake_coil_v"] == 0.0 and board.outputs()["state"] != "running"
        # The rows measured before the fault are all there, in order, and no new ones come.
        kept = np.concatenate([before, rig.advance(0)[0]])
        assert np.all(np.diff(kept[:, T]) > 0)
        assert rig.advance(0).shape[1] == 0
        clear()
        rig.reconnect()
        after = collect(rig, 300)
        assert len(after) >= 300 and not rig.faulted()[0] and after[0, T] > kept[-1, T]
        assert rig.status().reconnects == 1
        return status
    finally:
        rig.close()


def test_crc_errors_fault_the_link(board):
    def inject():
        board.inject("crc_errors", 1.0)
        return lambda: board.inject("crc_errors", 0.0)

    status = run_into(board, inject, "the link to the rig board is corrupt")
    assert "CRC errors" in status.fault and status.crc_errors > 10


def test_garbage_bytes_fault_the_link(board):
    def inject():
        board.inject("garbage", 1.0)
        return lambda: board.inject("garbage", 0.0)

    status = run_into(board, inject, "the link to the rig board is corrupt")
    assert status.garbage_bytes > 100 and "check the cable" in status.fault


def test_a_silent_board_is_detected_and_its_own_watchdog_has_stopped_it(board):
    def inject():
        board.inject("silent", True)
        return lambda: board.inject("silent", False)

    run_into(board, inject, "the rig board stopped answering: no sensor frame for 500 ms")


def test_a_pulled_cable_closes_the_pty_and_plugging_it_back_resumes(board):
    def inject():
        board.pull_cable(replug_after_s=0.3)
        return lambda: wait_for(lambda: os.path.exists(board.address), 2.0)  # plugged back in

    run_into(board, inject, "cable pulled or board powered off")


def test_a_board_that_comes_back_with_another_version_stays_faulted_with_the_reason(board):
    rig = connect(board.address, speed_step(2.0), **TOLERANT)
    try:
        collect(rig, 200)
        board.inject("wrong_version", True)
        board.pull_cable(replug_after_s=0.1)  # the board was swapped for one with other firmware
        assert wait_for(lambda: bool(rig.faulted()[0]), 5.0)
        assert wait_for(lambda: os.path.exists(board.address), 2.0)
        with pytest.raises(LinkError, match="speaks protocol version 2, this server speaks version 1"):
            rig.reconnect()
        assert rig.faulted()[0] and "protocol version 2" in rig.status().fault
        assert board.outputs()["motor_v"] == 0.0
    finally:
        board.inject("wrong_version", False)
        rig.close()


def test_sporadic_crc_errors_are_survived_and_counted(board):
    with connect(board.address, speed_step(3.0), **TOLERANT) as rig:
        board.inject("crc_errors", 0.01)
        try:
            rows = collect(rig, 3000)
        finally:
            board.inject("crc_errors", 0.0)
        status = rig.status()
    assert status.fault is None and len(rows) >= 3000
    assert status.crc_errors > 5
    # A frame lost is a period without a command: the board held its outputs (counted as missed).
    assert status.timing.lost_frames >= 1 and status.timing.missed_deadlines >= status.timing.lost_frames
    assert np.all(np.diff(rows[:, T]) > 0)


def test_estop_latches_the_board_and_faults_the_rig_until_reconnect(board):
    with connect(board.address, speed_step(4.0), **TOLERANT) as rig:
        before = collect(rig, 300)
        rig.estop()
        assert rig.faulted()[0] and rig.status().fault.startswith("e-stop")
        out = board.outputs()
        assert (out["state"], out["motor_v"], out["brake_coil_v"]) == ("tripped", 0.0, 0.0)
        rig.reconnect()  # CLEAR, CONFIGURE, START
        after = collect(rig, 200)
        assert len(after) >= 200 and after[0, T] > before[-1, T] and board.outputs()["state"] == "running"
