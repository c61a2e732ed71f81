"""Handshake, version check and the board's watchdog, over a real pty and a real TCP socket."""

from __future__ import annotations

import math
import os
import signal
import time
from dataclasses import replace

import pytest

from hardware import LinkError, connect
from hardware import protocol as P
from hardware.emulator import EmulatorProcess
from hardware.link import Link

from .conftest import collect, speed_step, wait_for

CONFIGURE = P.Configure(1000, 50, 10.0, 10.0, 10.0, 5.0, 10.0, 6.0, 18.0, 75.0, 100.0, 0.5)


def test_handshake_gives_the_boards_capabilities_and_a_round_trip(any_emulator):
    link = Link(any_emulator.address)
    try:
        caps = link.handshake()
        assert (caps.version, caps.encoder_lines, caps.quadrature, caps.adc_bits, caps.dac_bits) == (1, 1024, 4, 12, 12)
        assert caps.name == "dynolab-emu" and caps.flags & P.CAP_FREE_RUNNING
        ack, rtt = link.heartbeat(41)
        assert ack.seq == 41 and 0 < rtt < 0.1
        assert link.configure(CONFIGURE).result == P.CFG_OK
        with pytest.raises(LinkError, match="refused the configuration: control period outside"):
            link.configure(replace(CONFIGURE, period_us=20))
    finally:
        link.close()


def test_a_board_speaking_another_version_is_refused_with_both_versions_named(any_emulator):
    any_emulator.inject("wrong_version", True)
    try:
        with pytest.raises(LinkError, match=r"speaks protocol version 2, this server speaks version 1"):
            connect(any_emulator.address, speed_step())
    finally:
        any_emulator.inject("wrong_version", False)
    # The refusal sent no command: the board never left idle.
    assert any_emulator.outputs()["state"] == "idle"


def test_the_boards_watchdog_stops_the_motor_and_releases_the_brake_when_commands_stop():
    with EmulatorProcess("pty", seed=1, free_running=False) as emulator:  # the board's own clock
        link = Link(emulator.address)
        try:
            link.handshake()
            link.configure(replace(CONFIGURE, watchdog_ms=100))
            link.send(P.Start())
            frames = []
            deadline = time.monotonic() + 0.3
            while time.monotonic() < deadline:  # 0.3 s of 2.0 V to the motor, 1.0 V to the brake amp (LSB 4.88 mV)
                for msg in link.receive(0.01):
                    if isinstance(msg, P.Sensor):
                        link.send(P.Command(msg.sample, 410, 205))
            outputs = emulator.outputs()
            assert outputs["state"] == "running" and outputs["motor_v"] == pytest.approx(2.0, abs=0.01)
            stopped_at = time.monotonic()
            while time.monotonic() - stopped_at < 0.5:  # then nothing
                frames += [m for m in link.receive(0.01) if isinstance(m, P.Sensor)]
            tripped = [f for f in frames if f.status & P.ST_WATCHDOG]
            assert tripped, "the watchdog did not fire"
            last = tripped[0]
            # It fired after the 100 ms watchdog time, counted in the board's 1 ms ticks (plus this host's slack).
            fired_after_s = (last.sample - frames[0].sample) * 1e-3
            assert 0.095 <= fired_after_s <= 0.3
            assert (last.motor_code, last.brake_code) == (0, 0)
            board = emulator.outputs()
            assert (board["state"], board["motor_v"], board["brake_coil_v"]) == ("tripped", 0.0, 0.0)
            # Latched: it answers heartbeats with the trip, and START is refused until CLEAR.
            ack, _ = link.heartbeat(2)
            assert ack.status & P.ST_WATCHDOG
            link.send(P.Clear())
            ack, _ = link.heartbeat(3)
            assert not ack.status & P.ST_TRIPPED
        finally:
            link.close()


def test_a_stalled_server_loop_is_caught_by_the_board_and_the_rig_faults_safe(emulator):
    rig = connect(emulator.address, speed_step(), watchdog_ms=200, link_timeout_s=0.5)  # a shared test host
    try:
        before = collect(rig, 300)
        assert len(before) >= 300 and not rig.faulted()[0]
        pid = rig._process.pid
        os.kill(pid, signal.SIGSTOP)  # the real-time process stops dead, as a wedged server would
        try:
            assert wait_for(lambda: emulator.outputs()["state"] == "tripped", 3.0)
            assert emulator.outputs()["motor_v"] == 0.0 and emulator.outputs()["brake_coil_v"] == 0.0
        finally:
            os.kill(pid, signal.SIGCONT)
        assert wait_for(lambda: bool(rig.faulted()[0]), 3.0)
        assert "watchdog stopped the rig: it had no command for 200 ms" in rig.status().fault
        rig.reconnect()
        after = collect(rig, 200)
        assert len(after) >= 200 and after[0, 0] > before[-1, 0]  # the recording goes on
        assert not math.isnan(after[-1, 3])
    finally:
        rig.close()
