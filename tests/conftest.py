"""Fixtures shared by the app and browser tests: the rig board's firmware emulator (hardware.emulator)
in a process of its own, serving the board protocol on a loopback TCP port at the board's own clock."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import pytest

from hardware.emulator import EmulatorProcess


@pytest.fixture
def emulators() -> Iterator[Callable[[], EmulatorProcess]]:
    """``emulators()``: a new emulator, stopped after the test (for faults injected into it)."""
    made: list[EmulatorProcess] = []

    def make() -> EmulatorProcess:
        made.append(EmulatorProcess("tcp", seed=len(made) + 1))
        return made[-1]

    yield make
    for e in made:
        e.stop()


@pytest.fixture(scope="module")
def rig_emulator() -> Iterator[EmulatorProcess]:
    """One emulator for a module; ``.address`` is its pyserial address, ``socket://127.0.0.1:PORT``."""
    with EmulatorProcess("tcp", seed=7) as emulator:
        yield emulator
