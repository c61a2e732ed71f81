"""``dynolab rig emulate`` serves the emulator on 127.0.0.1 and prints where to connect."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import pytest

from hardware.link import Link

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("where", [["--pty"], ["--port", "0"]])
def test_rig_emulate_prints_an_address_that_answers_the_handshake(where):
    with subprocess.Popen([sys.executable, "-m", "app.cli", "rig", "emulate", *where, "--seed", "4"], cwd=ROOT,
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) as proc:
        _handshake_with(proc, where)


def _handshake_with(proc: subprocess.Popen, where: list[str]) -> None:
    try:
        line = proc.stdout.readline()
        assert line.startswith("rig board emulator: connect to "), proc.stderr.read() if proc.poll() else line
        address = line.rsplit(" ", 1)[1].strip()
        assert address.startswith("socket://127.0.0.1:") if where[0] == "--port" else Path(address).exists()
        link = Link(address)
        try:
            caps = link.handshake()
            assert caps.version == 1 and caps.encoder_lines == 1024 and not caps.flags  # on its own clock
        finally:
            link.close()
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            assert proc.wait(10) == 0, "Ctrl-C did not end the emulator with status 0"
        finally:
            proc.kill()  # never left running (and the test never hung) whatever happened above
