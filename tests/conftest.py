"""Fixtures shared by the app and browser tests: the rig-board emulator on a loopback TCP port."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class Emulator:
    """A firmware emulator (the simulated rig behind the board protocol) in a process of its own."""

    port: int
    proc: subprocess.Popen | None = None

    @property
    def address(self) -> str:
        """Its pyserial address."""
        return f"socket://127.0.0.1:{self.port}"

    def start(self) -> Emulator:
        self.proc = subprocess.Popen([sys.executable, "-m", "hardware.emulator", "--port", str(self.port)],
                                     cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        deadline = time.monotonic() + 30
        while True:
            try:
                socket.create_connection(("127.0.0.1", self.port), timeout=0.2).close()
                return self
            except OSError:
                if self.proc.poll() is not None or time.monotonic() > deadline:
                    self.proc.kill()
                    err = self.proc.stderr.read().decode() if self.proc.stderr else ""
                    raise RuntimeError(f"the rig emulator did not start: {err[-2000:]}") from None
                time.sleep(0.05)

    def stop(self, *, kill: bool = False) -> None:
        """Stop it (``kill``: at once, as a cable pulled mid-run)."""
        if self.proc is None:
            return
        self.proc.kill() if kill else self.proc.terminate()
        try:
            self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        if self.proc.stderr:
            self.proc.stderr.close()
        self.proc = None


@pytest.fixture
def emulators() -> Iterator[Callable[[], Emulator]]:
    """``emulators()``: a new emulator on a free port, stopped after the test."""
    made: list[Emulator] = []

    def make() -> Emulator:
        made.append(Emulator(_free_port()).start())
        return made[-1]

    yield make
    for e in made:
        e.stop()


@pytest.fixture(scope="module")
def rig_emulator() -> Iterator[str]:
    """One emulator for a module; its pyserial address, ``socket://127.0.0.1:PORT``."""
    emulator = Emulator(_free_port()).start()
    yield emulator.address
    emulator.stop()
