"""Stopped rigs give their sandboxes back: a small pool shared by students who load code and walk away.

Each loaded controller is a sandboxed interpreter on a slot (a host uid of
its own). A student who loads code on stopped rigs (``"run": false``) held a
slot per rig for as long as the session lived; here each test fills a small
pool that way first (the problem: every slot held by rigs doing nothing),
then shows what a student sees: the slots come back after the idle time, or
at once when another student needs one; one student holds at most their
cap; and with every slot driving a running rig the next student is told so
at once, 503 with Retry-After, not after a 30 s wait.

Each server gets slot uids and lock files of its own, so tests on other
checkouts of this machine (on the default uids) are not touched.
"""

from __future__ import annotations

import random
import time

import pytest

from labs.builtin.pid_tuning.reference import PI_CODE
from sandbox import launcher

STEP = {"reference": {"kind": "step", "amplitude": 5.0, "start_s": 0.1}}


@pytest.fixture(autouse=True)
def _sandbox(sandbox_host):
    pass


@pytest.fixture
def pool_server(start_live, make_settings, tmp_path):
    """``pool_server(**settings)``: a server with its own small pool of sandbox slots."""

    def start(**overrides):
        # Far from the default 60000…60255 that other test runs on this machine use.
        base = random.randrange(63000, 64900, 16)
        settings = make_settings(tmp_path / f"data-{base}", sandbox_uid_base=base,
                                 sandbox_lock_dir=tmp_path / f"slots-{base}", **overrides)
        return start_live(settings)

    return start


def held(live) -> dict[int, int]:
    """Slot uid → its processes now (bwrap and the interpreter under it), for the uids that have any."""
    s = live.settings
    counts = {uid: len(launcher.processes_of(uid)) for uid in range(s.sandbox_uid_base,
                                                                      s.sandbox_uid_base + s.sandbox_slots)}
    return {uid: n for uid, n in counts.items() if n}


def stopped_sessions_with_code(c, n: int) -> list[str]:
    """``n`` stopped rigs, each with the student's controller loaded and not run (the issue's recipe)."""
    ids = []
    for _ in range(n):
        r = c.post("/sessions", json={"rig": "fractional", "setup": STEP})
        assert r.status_code == 201, r.text
        sid = r.json()["id"]
        r = c.put(f"/sessions/{sid}/controller", json={"code": PI_CODE, "run": False})
        assert r.status_code == 200, r.text
        ids.append(sid)
    return ids


def runs_and_tracks(c, sid: str, wait_for) -> None:
    """The rig runs with the student's PI and follows its 5 rad/s step (the code is loaded, as it was)."""
    r = c.patch(f"/sessions/{sid}", json={"action": "run"})
    assert r.status_code == 200, r.text
    wait_for(lambda: c.get(f"/sessions/{sid}").json()["samples"] >= 1500, timeout=20)
    s = c.get(f"/sessions/{sid}").json()
    assert s["status"] == "running", s["message"]
    assert c.get(f"/sessions/{sid}/latest").json()["sample"]["velocity"] == pytest.approx(5.0, abs=0.25)


def test_stopped_rigs_give_their_sandboxes_back_after_the_idle_time(pool_server, wait_for):
    live = pool_server(sandbox_slots=4, sandbox_idle_s=2.0)
    _, c = live.user_client()
    ids = stopped_sessions_with_code(c, 3)
    # The problem: three rigs doing nothing hold three slots (two processes each).
    before = held(live)
    assert len(before) == 3 and sum(before.values()) == 6, before
    began = time.monotonic()
    wait_for(lambda: not held(live), timeout=10)
    # Let go at the idle time (checked each second), not before.
    assert time.monotonic() - began >= 2.0 - 1.0 - 0.5
    for sid in ids:  # as far as the student can tell, the code is still loaded
        controller = c.get(f"/sessions/{sid}/controller").json()
        assert controller["active"] is True and controller["code"] == PI_CODE and controller["fault"] is None
    runs_and_tracks(c, ids[0], wait_for)
    assert len(held(live)) == 1  # a sandbox again, for the rig that runs
    c.patch(f"/sessions/{ids[0]}", json={"action": "stop"})
    c.close()


def test_another_student_gets_the_longest_stopped_rigs_sandbox_at_once(pool_server, wait_for):
    live = pool_server(sandbox_slots=2, sandbox_idle_s=600.0)
    _, first = live.user_client(name="walks-away")
    older, newer = stopped_sessions_with_code(first, 2)
    # The problem: the whole pool held by one student's stopped rigs, for ten minutes.
    assert len(held(live)) == 2
    _, second = live.user_client(name="needs-one")
    sid = second.post("/sessions", json={"rig": "fractional", "setup": STEP}).json()["id"]
    began = time.monotonic()
    r = second.put(f"/sessions/{sid}/controller", json={"code": PI_CODE, "run": True})
    assert r.status_code == 200, r.text
    assert time.monotonic() - began < 10  # not the 30 s wait for a slot that never came
    assert len(held(live)) == 2
    # The longest-stopped rig's sandbox was the one let go; the newer one kept its own.
    batches = live.app.state.live.runner.controllers.batches
    assert batches[older].released and not batches[newer].released
    # The first student's code is still loaded there: Run starts it again (the newer stopped rig's slot goes).
    assert first.get(f"/sessions/{older}/controller").json()["active"] is True
    runs_and_tracks(first, older, wait_for)
    assert batches[newer].released
    for c, s in ((first, older), (second, sid)):
        c.patch(f"/sessions/{s}", json={"action": "stop"})
        c.close()


def test_one_student_holds_at_most_their_own_share_of_sandboxes(pool_server, wait_for):
    # Three running rigs allowed, so the refusal below is the sandbox cap's, not the run limit's.
    live = pool_server(sandbox_slots=8, sandbox_idle_s=600.0, max_sandboxes_per_student=2, max_live_per_student=3)
    _, c = live.user_client()
    ids = stopped_sessions_with_code(c, 4)
    # Four rigs loaded, two sandboxes: the two loaded last.
    assert len(held(live)) == 2
    batches = live.app.state.live.runner.controllers.batches
    assert [batches[s].released for s in ids] == [True, True, False, False]
    assert all(c.get(f"/sessions/{s}/controller").json()["active"] for s in ids)
    # Both of their sandboxes drive running rigs: a third is refused at once, with the reason.
    for sid in ids[2:]:
        assert c.patch(f"/sessions/{sid}", json={"action": "run"}).status_code == 200
    r = c.patch(f"/sessions/{ids[0]}", json={"action": "run"})
    assert r.status_code == 409, r.text
    assert r.json()["error"]["code"] == "limit" and "2 sandboxes" in r.json()["error"]["message"]
    assert c.get(f"/sessions/{ids[0]}").json()["status"] == "stopped"
    for sid in ids[2:]:
        c.patch(f"/sessions/{sid}", json={"action": "stop"})
    c.close()


@pytest.mark.parametrize(("short", "words"), [
    ({"sandbox_slots": 2}, "All 2 sandboxes of this server are in use"),
    ({"sandbox_slots": 8, "bench_sandboxes": 2}, "All 2 sandboxes for students' own controllers are driving"),
])
def test_with_every_sandbox_driving_a_rig_the_next_student_is_told_at_once(pool_server, short, words):
    live = pool_server(sandbox_idle_s=600.0, **short)
    _, late = live.user_client(name="comes-late")
    (loaded,) = stopped_sessions_with_code(late, 1)  # loaded first, then left stopped: its sandbox goes below
    clients = []
    for name in ("runs-a", "runs-b"):
        _, c = live.user_client(name=name)
        (sid,) = stopped_sessions_with_code(c, 1)
        assert c.patch(f"/sessions/{sid}", json={"action": "run"}).status_code == 200
        clients.append((c, sid))
    assert len(held(live)) == 2
    sid = late.post("/sessions", json={"rig": "fractional", "setup": STEP}).json()["id"]
    began = time.monotonic()
    r = late.put(f"/sessions/{sid}/controller", json={"code": PI_CODE, "run": True})
    waited = time.monotonic() - began
    assert r.status_code == 503, r.text
    assert waited < 10  # told at once, not after the launcher's 30 s
    assert int(r.headers["Retry-After"]) >= 1
    error = r.json()["error"]
    assert error["code"] == "sandbox_busy" and error["field"] == "code" and words in error["message"]
    assert late.get(f"/sessions/{sid}/controller").json()["active"] is False
    # Run on the rig whose sandbox went: the same answer; its code stays loaded for later.
    r = late.patch(f"/sessions/{loaded}", json={"action": "run"})
    assert r.status_code == 503 and r.json()["error"]["code"] == "sandbox_busy", r.text
    assert late.get(f"/sessions/{loaded}").json()["status"] == "stopped"
    assert late.get(f"/sessions/{loaded}/controller").json()["active"] is True
    for c, s in clients:  # the running rigs were not touched
        assert c.get(f"/sessions/{s}").json()["status"] == "running"
        c.patch(f"/sessions/{s}", json={"action": "stop"})
        c.close()
    late.close()


def test_two_students_asking_at_once_for_the_last_sandbox_get_one_each_answer(pool_server):
    """The count and the claim are one step: two loads at the same moment cannot both take the last sandbox."""
    from concurrent.futures import ThreadPoolExecutor

    live = pool_server(sandbox_slots=8, bench_sandboxes=1, sandbox_idle_s=600.0)
    asks = []
    for name in ("asks-a", "asks-b"):
        _, c = live.user_client(name=name)
        asks.append((c, c.post("/sessions", json={"rig": "fractional", "setup": STEP}).json()["id"]))
    with ThreadPoolExecutor(2) as pool:
        answers = list(pool.map(lambda a: a[0].put(f"/sessions/{a[1]}/controller",
                                                   json={"code": PI_CODE, "run": True}), asks))
    assert sorted(r.status_code for r in answers) == [200, 503], [r.text for r in answers]
    assert len(held(live)) == 1
    for c, sid in asks:
        c.patch(f"/sessions/{sid}", json={"action": "stop"})
        c.close()
