"""The per-period protocol: a shared page each side watches, then sleeps on its pipe for a doorbell.

Watching is what makes a sandboxed grade cost little more than an
in-process one; sleeping is what it falls back to when the other side is
slow or has no core. Either way the run is the same, and nothing the
runner does with the page or the pipes can block or crash the parent.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import sandbox
from tests.conftest import require_sandbox

from .conftest import PID, RUNNER, run


def config(watch: bool) -> sandbox.SandboxConfig:
    require_sandbox()
    return dataclasses.replace(sandbox.default_config(), watch=watch)


def test_watching_and_ringing_every_message_give_the_same_run():
    watched = run(PID, steps=3000, k=3, config=config(True))
    rung = run(PID, steps=3000, k=3, config=config(False))
    assert watched.fault is None and rung.fault is None
    assert np.array_equal(watched.volts, rung.volts)
    # And it regulates: PI on τω' = Kω·u − ω settles at the 5 rad/s reference.
    assert rung.velocity[-1] == pytest.approx([5.0] * 3, abs=0.05)


@pytest.mark.parametrize("watch", [True, False])
def test_an_exception_is_reported_the_same_whether_watched_or_rung(watch):
    code = PID.replace("e = m.reference", "if t > 0.05:\n            raise KeyError('gain')\n        e = m.reference")
    r = run(code, steps=200, config=config(watch))
    assert r.fault is not None and r.fault.kind == "exception"
    assert "KeyError at t = 0.0510 s" in r.fault.message and r.fault.line == 9
    assert len(r.volts) == 51


def test_a_step_slower_than_the_watch_is_slept_for_and_answered():
    # 3 ms a step: far past the ≈ 70 µs the parent watches for, so every answer comes through the doorbell.
    slow = PID.replace("e = m.reference", "time.sleep(0.003)\n        e = m.reference")
    fast = run(PID, steps=60, config=config(True))
    r = run("import time\n" + slow, steps=60, config=config(True))
    assert r.fault is None
    assert np.array_equal(r.volts, fast.volts)
    assert r.seconds > 60 * 0.003


def test_a_runner_that_never_reads_its_doorbells_cannot_block_the_grader():
    # It says it sleeps (so the parent rings every message) and never reads the pipe: 70 000 doorbells are
    # more than a pipe holds (64 KiB); a blocking write would hang the grader there.
    code = RUNNER + """
def never_read(words, index, last, *_):
    while words[index] == last:
        pass
    return words[index]

runner['sleep_until_changed'] = never_read

class Controller:
    def reset(self, params):
        self.words = next(memoryview(o).cast('q') for o in gc.get_objects() if type(o).__name__ == 'mmap')
        self.flag = runner['CHILD_WAITING']

    def step(self, t, m):
        self.words[self.flag] = 1
        return 1.0
"""
    limits = sandbox.Limits(cpu_s=90, start_s=20.0, step_s=5.0)  # its runner spins the whole run: room on a busy CI
    r = run(code, steps=70_000, limits=limits, config=config(True))
    assert r.fault is None, r.fault
    assert len(r.volts) == 70_000 and np.all(r.volts == 1.0)


def test_a_reset_rebuilds_every_controller_in_the_same_sandbox():
    code = """
class Controller:
    def reset(self, params):
        self.n = 0
    def step(self, t, m):
        self.n += 1
        return float(self.n)
"""
    require_sandbox()
    for watch in (True, False):
        with sandbox.SandboxedController(code, [{}, {}], (-100.0, 100.0), config=config(watch)) as c:
            uid = c.uid
            meas = np.zeros((2, len(sandbox.FIELDS)))
            assert [list(c.step(meas)) for _ in range(3)] == [[1.0, 1.0], [2.0, 2.0], [3.0, 3.0]]
            c.reset()
            assert list(c.step(meas)) == [1.0, 1.0]
            assert c.uid == uid and c.running
