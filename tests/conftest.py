"""Fixtures shared by the tests: the rig board's firmware emulator (hardware.emulator) in a process of its
own, serving the board protocol on a loopback TCP port at the board's own clock; and the sandbox's host."""

from __future__ import annotations

import importlib.util
import os
import shutil
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from types import ModuleType

import pytest
from pwdlib import PasswordHash
from pwdlib.hashers.argon2 import Argon2Hasher

import app  # noqa: F401  (first: through sim it sets OpenBLAS to one thread before numpy loads; see sim/__init__)
import sandbox
from app import security
from hardware.emulator import EmulatorProcess


def load_helper(name: str, path: Path) -> ModuleType:
    """A helper module that sits beside the tests (no package to import it from), registered as ``name``."""
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None, path
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def require_sandbox() -> None:
    """Skip where this machine cannot have the sandbox (not root, or no bubblewrap: `make test` installs it
    when it runs as root); anywhere else a sandbox that cannot start is a failure, not a skip."""
    if os.geteuid() != 0 or shutil.which("bwrap") is None:
        pytest.skip("the sandbox needs root and bubblewrap (`make test` as root installs it)")
    try:
        sandbox.probe()
    except sandbox.SandboxUnavailable as exc:
        pytest.fail(f"the sandbox cannot start on a machine that should have it: {exc}")


@pytest.fixture
def sandbox_host() -> None:
    require_sandbox()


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


#: argon2id at its cheapest (one pass over 1 MiB, one lane): ~1 ms, where the server's own parameters cost
#: ~0.4 s of CPU (3 passes over 64 MiB in 4 lanes) for every user a test adds and every login it makes.
_CHEAP_HASH = PasswordHash((Argon2Hasher(time_cost=1, memory_cost=1024, parallelism=1),))


@pytest.fixture(scope="module", autouse=True)
def cheap_password_hash(request) -> Iterator[None]:
    """Passwords hashed and checked with cheap argon2 parameters in this module's in-process servers: the same
    code (pwdlib's argon2id, the login gate, the unknown-user check against a dummy hash) at a thousandth of
    the cost. A module whose point is what a real check costs (login storms, queues, limits) sets
    ``REAL_PASSWORD_HASH = True`` and keeps the server's parameters. Hashes are verified with the parameters
    stored in them, so a user added under either verifies under the other."""
    if getattr(request.module, "REAL_PASSWORD_HASH", False):
        yield
        return
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(security, "_hasher", _CHEAP_HASH)
        mp.setattr(security, "_DUMMY_HASH", _CHEAP_HASH.hash("dynolab-no-such-user"))
        yield
