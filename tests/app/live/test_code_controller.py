"""Run on my rig: a student's own controller drives their live rig in the sandbox, in real time.

Over real HTTP: the code is loaded and runs the rig from rest; it reads the
sensors (its output says what it saw); a syntax error is a 422 at its line;
a controller too slow for real time, or one that hangs, faults its own rig
with the reason while a rig beside it keeps real time; deleting the session
ends the sandbox.
"""

from __future__ import annotations

import time

import pytest

from labs.builtin.pid_tuning.reference import PI_CODE
from sandbox import launcher

STEP = {"reference": {"kind": "step", "amplitude": 5.0, "start_s": 0.1}}


@pytest.fixture(autouse=True)
def _sandbox(sandbox_host):
    pass


def _session(c, run: bool = False) -> str:
    r = c.post("/sessions", json={"rig": "fractional", "setup": STEP, "run": run})
    assert r.status_code == 201, r.text
    return r.json()["id"]


def _last_velocity(c, sid: str) -> float:
    return c.get(f"/sessions/{sid}/latest").json()["sample"]["velocity"]


def test_my_pi_drives_my_rig_in_real_time_and_says_what_it_saw(sqlite_server, wait_for):
    _, c = sqlite_server.user_client()
    sid = _session(c)
    code = PI_CODE.replace("        e = m.reference - m.velocity_rad_s",
                           "        if t == 0.0:\n            print('first reading', m)\n"
                           "        e = m.reference - m.velocity_rad_s")
    r = c.put(f"/sessions/{sid}/controller", json={"code": code, "run": True})
    assert r.status_code == 200, r.text
    assert r.json()["active"] is True and r.json()["fault"] is None
    began = time.monotonic()
    wait_for(lambda: c.get(f"/sessions/{sid}").json()["samples"] >= 1500, timeout=20)
    s = c.get(f"/sessions/{sid}").json()
    assert s["status"] == "running"
    # Real time: about one sample a millisecond since it started (the scheduler's pace, not faster).
    assert s["samples"] <= 1000 * (time.monotonic() - began) + 100
    c.patch(f"/sessions/{sid}", json={"action": "stop"})
    # PI on the rig's 1.52 (rad/s)/V motor: at the 5 rad/s reference well within 1.5 s.
    assert _last_velocity(c, sid) == pytest.approx(5.0, abs=0.25)
    out = c.get(f"/sessions/{sid}/controller").json()
    assert "first reading Measurements(t=0.0" in out["output"] and "velocity_rad_s" in out["output"]
    # Back to the built-in law.
    assert c.delete(f"/sessions/{sid}/controller").status_code == 204
    assert c.get(f"/sessions/{sid}/controller").json()["active"] is False
    c.delete(f"/sessions/{sid}")
    c.close()


def test_a_syntax_error_is_a_422_at_its_line_and_the_rig_keeps_its_law(sqlite_server):
    _, c = sqlite_server.user_client()
    sid = _session(c)
    r = c.put(f"/sessions/{sid}/controller", json={"code": PI_CODE.replace("def step(self, t, m):", "def step(")})
    assert r.status_code == 422, r.text
    err = r.json()["error"]
    assert err["field"] == "code" and "SyntaxError (line 12)" in err["message"]
    assert c.get(f"/sessions/{sid}/controller").json()["active"] is False
    c.delete(f"/sessions/{sid}")
    c.close()


@pytest.mark.parametrize(("slow", "words"), [
    # 2 ms of work a 1 ms period: a tick's 25 periods take twice their real time.
    ("import time\n_busy = lambda: time.sleep(0.002)\n", "too slow for real time"),
    # 0.8 ms a 1 ms period: it keeps up, but takes more than its share of the engine.
    ("import time\n_busy = lambda: time.sleep(0.0008)\n", "too slow for real time"),
    # Hung: the per-step deadline.
    ("_busy = lambda: [None for _ in iter(int, 1)]\n", "did not answer within 0.1 s"),
])
def test_a_slow_controller_faults_its_own_rig_and_the_next_one_keeps_real_time(sqlite_server, wait_for, slow,
                                                                              words):
    _, c = sqlite_server.user_client()
    other, mine = _session(c, run=True), _session(c)
    first = "        e = m.reference - m.velocity_rad_s"
    code = slow + PI_CODE.replace(first, "        if t > 0.2:\n            _busy()\n" + first)
    assert c.put(f"/sessions/{mine}/controller", json={"code": code, "run": True}).status_code == 200
    began_other = c.get(f"/sessions/{other}").json()["samples"]
    t0 = time.monotonic()
    faulted = wait_for(lambda: (s := c.get(f"/sessions/{mine}").json())["status"] == "faulted" and s, timeout=20)
    assert words in faulted["message"] and faulted["message"].startswith("Your controller stopped the rig")
    time.sleep(1.0)
    elapsed = time.monotonic() - t0
    done_other = c.get(f"/sessions/{other}").json()
    assert done_other["status"] == "running"
    # The rig beside it went on at 1 kHz: at most the slack or the deadline (0.1 s) lost, a tick or two more.
    assert done_other["samples"] - began_other >= 1000 * elapsed - 250
    fault = c.get(f"/sessions/{mine}/controller").json()["fault"]
    assert fault["kind"] == "timeout"
    for sid in (mine, other):
        c.delete(f"/sessions/{sid}")
    c.close()


def test_deleting_the_session_ends_its_sandbox(sqlite_server, wait_for):
    _, c = sqlite_server.user_client()
    sid = _session(c)
    assert c.put(f"/sessions/{sid}/controller", json={"code": PI_CODE}).status_code == 200
    uid = sqlite_server.app.state.live.runner.controllers.batches[sid]._controller.uid
    assert launcher.processes_of(uid)
    assert c.delete(f"/sessions/{sid}").status_code == 204
    wait_for(lambda: not launcher.processes_of(uid), timeout=5)
    c.close()


def test_a_server_restart_says_the_students_controller_was_unloaded(start_live, make_settings, tmp_path, wait_for):
    settings = make_settings(tmp_path)
    live = start_live(settings)
    username, c = live.user_client("student", "coder", "cr")
    sid = _session(c)
    assert c.put(f"/sessions/{sid}/controller", json={"code": PI_CODE, "run": True}).status_code == 200
    wait_for(lambda: c.get(f"/sessions/{sid}").json()["samples"] > 300, timeout=30)
    c.close()
    live.shut_down()

    again = start_live(settings)
    with again.client() as c2:
        c2.headers.update(again.bearer(username))
        s = c2.get(f"/sessions/{sid}").json()
        # Run now would start the built-in law: the student is told, not left to find out from the plots.
        assert s["status"] == "stopped" and "Your own controller was unloaded" in s["message"]
        assert c2.get(f"/sessions/{sid}/controller").json()["active"] is False



def test_the_time_a_busy_machine_takes_is_not_counted_against_the_students_code():
    """A controller that works 0.2 ms of each 1 ms period (its share is 0.5) shares its core with four busy
    loops (a loaded server at 9 am): in wall time a period takes ~1 ms (with 0.35 ms of work the rule alone
    faulted it, "728 µs on average"), but the part spent waiting for the CPU is the machine's, so the rig runs
    on. 0.2 ms, not more: the engine's own overhead per period (~0.18 ms measured beside another test
    worker's load, 533 µs in all with 0.35 ms of work) must stay inside the 0.5 ms share."""
    import os
    import subprocess
    import sys

    import numpy as np

    from app.live.code import CodeBatch
    from sim.rigs import RIGS

    rig = RIGS["fractional"]
    config = rig.config(rig.validate({"reference.kind": "step", "reference.amplitude": 5.0}))
    work = ("import time\n\ndef _busy():\n    end = time.perf_counter() + 0.0002\n"
            "    while time.perf_counter() < end:\n        pass\n")
    code = work + PI_CODE.replace("        e = m.reference - m.velocity_rad_s",
                                  "        _busy()\n        e = m.reference - m.velocity_rad_s")
    batch = CodeBatch.start(config, np.random.default_rng(1), code)
    loop = "import time\nend = time.time() + 20\nwhile time.time() < end: pass"
    hogs = [subprocess.Popen([sys.executable, "-c", loop]) for _ in range(4)]
    try:
        core = {min(os.sched_getaffinity(0))}
        for pid in [*(h.pid for h in hogs), *launcher.processes_of(batch._controller.uid)]:  # the runner's too
            os.sched_setaffinity(pid, core)
        before, began = batch._controller.queued_s(), time.monotonic()
        for _ in range(60):  # 1.5 s in 25 ms ticks, as the live scheduler steps a rig
            tick = time.monotonic()
            batch.advance(25)
            time.sleep(max(0.0, 0.025 - (time.monotonic() - tick)))
        waited, elapsed = batch._controller.queued_s() - before, time.monotonic() - began
        assert batch.fault is None, batch.fault.message
        # The test tested something: the runner waited for its core for a good part of the run.
        assert waited > 0.15 * elapsed, (waited, elapsed)
    finally:
        for h in hogs:
            h.kill()
            h.wait()
        batch.close()
