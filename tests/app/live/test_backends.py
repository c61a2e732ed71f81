"""One session, three backends: the same assertions on the simulator, on the emulated board and on the
simulator driven by the student's own code.

As TCLab tests its model and its hardware with one fixture, ``backend`` is
parametrised over all three: a student's session is made the same way except
for the one switch (``hardware``: a registered rig in the student's booked
slot; ``code``: their PI loaded in the sandbox in place of the built-in law),
and streams, recordings, stop and the physics are checked the same way. The
board is the firmware emulator behind the real protocol on a loopback port,
driven through pyserial by the hardware layer.
"""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

import httpx
import numpy as np
import pytest

from hardware.emulator import EmulatorProcess
from labs.builtin.pid_tuning.reference import PI_CODE

#: Quick to stop a board whose page went (the settings' default is 30 s).
SERVER_SETTINGS = {"rig_allowed_addresses": ["127.0.0.1:1024-65535"], "rig_unwatched_stop_s": 2.0}
STEP_RAD_S = 10.0  # the default reference: a 10 rad/s step at t = 0.5 s


@dataclass
class Backend:
    name: str
    student: httpx.Client
    token: str
    extra: dict[str, Any] = field(default_factory=dict)
    rig_id: int | None = None
    teacher: httpx.Client | None = None
    emulator: EmulatorProcess | None = None
    #: The student's own controller, loaded once the session is made (the code backend).
    code: str | None = None

    def open(self, body: dict[str, Any]) -> httpx.Response:
        """POST the session (its run, for the code backend, once the controller is loaded): the session."""
        if self.code is None:
            return self.student.post("/sessions", json={"recording": True, **body, **self.extra})
        run = body.get("run", False)
        r = self.student.post("/sessions", json={"recording": True, **body, "run": False})
        if r.status_code != 201:
            return r
        loaded = self.student.put(f"/sessions/{r.json()['id']}/controller", json={"code": self.code, "run": run})
        assert loaded.status_code == 200, loaded.text
        return self.student.get(f"/sessions/{r.json()['id']}")


def _slot_now(slot_s: float) -> str:
    now = datetime.now(UTC).timestamp()
    return datetime.fromtimestamp(now - now % slot_s, UTC).isoformat()


@contextmanager
def _backend(kind: str, request, live, emulator: EmulatorProcess | None = None) -> Iterator[Backend]:
    course = f"be-{kind}-{request.node.name[-12:]}"
    username, student = live.user_client("student", course, "be")
    token = live.token(username)
    try:
        if kind == "simulator":
            yield Backend("simulator", student, token)
        elif kind == "code":
            request.getfixturevalue("sandbox_host")
            yield Backend("code", student, token, code=PI_CODE)
        else:
            emulator = emulator or request.getfixturevalue("rig_emulator")
            _, teacher = live.user_client("instructor", course, "bt")
            rig = teacher.post("/hardware", json={"name": "Bench 1", "address": emulator.address}).json()
            r = teacher.post(f"/hardware/{rig['id']}/bookings", json={"starts_at": _slot_now(rig["slot_s"]),
                                                                       "student": username})
            assert r.status_code == 201, r.text
            try:
                yield Backend("board", student, token, {"hardware": rig["id"]}, rig["id"], teacher, emulator)
            finally:
                teacher.delete(f"/hardware/{rig['id']}")
                teacher.close()
    finally:
        for s in student.get("/sessions").json()["data"]:
            student.delete(f"/sessions/{s['id']}")
        student.close()


@pytest.fixture(params=["simulator", "board", "code"])
def backend(request, sqlite_server) -> Iterator[Backend]:
    """A student ready to open a session on the simulator, on the emulated board in their booked slot, or on the
    simulator with their own controller."""
    with _backend(request.param, request, sqlite_server) as b:
        yield b


@pytest.fixture
def board(request, sqlite_server) -> Iterator[Backend]:
    """The board backend alone, for what only a physical rig does."""
    with _backend("board", request, sqlite_server) as b:
        yield b


def _columns(frames: list[dict[str, Any]], names: tuple[str, ...]) -> dict[str, np.ndarray]:
    samples = [f for f in frames if f["type"] == "samples"]
    return {n: np.concatenate([np.asarray(f["data"][n], float) for f in samples]) for n in names}


def test_a_session_streams_records_tracks_its_step_and_stops(backend, sqlite_server, collect_frames, wait_for):
    r = backend.open({"rig": "fractional", "name": "step", "run": True})
    assert r.status_code in (200, 201), r.text
    s = r.json()
    assert s["status"] == "running"
    assert (s["hardware"] is not None) == (backend.name == "board")
    url = sqlite_server.stream_url(s["id"], backend.token, "from=0&columns=t,reference,velocity")
    frames = asyncio.run(collect_frames(url, until_samples=3200, seconds=8.0))
    data = _columns(frames, ("t", "reference", "velocity"))
    starts = [f["start"] for f in frames if f["type"] == "samples"]
    lengths = [len(f["data"]["t"]) for f in frames if f["type"] == "samples"]
    # Every sample once, in order: each frame starts where the one before it ended.
    assert starts[0] == 0 and all(a + n == b for a, n, b in zip(starts, lengths, starts[1:]))
    t, ref, v = data["t"], data["reference"], data["velocity"]
    assert len(t) >= 3000
    dt = s["sample_period_s"]
    assert np.all(np.diff(t) > 0) and np.median(np.diff(t)) == pytest.approx(dt, rel=1e-6)
    # Physics: at rest before the step, then within 3 % of the 10 rad/s step by t = 2.5 s (the built-in PID's
    # closed loop settles in ≈ 2 s on the 1.52/(1.01 s + 1) plant, the student's PI, Kp 4 and Ki 9, with
    # ζ ≈ 0.95 and ωn ≈ 3.7 rad/s, in ≈ 1.2 s), whatever the backend.
    assert np.all(np.abs(v[t < 0.45]) < 0.3)
    assert np.all(ref[t > 0.55] == pytest.approx(STEP_RAD_S))
    late = (t > 2.5) & (t < 3.0)
    assert late.sum() > 100 and abs(v[late].mean() - STEP_RAD_S) < 0.03 * STEP_RAD_S

    stopped = backend.student.patch(f"/sessions/{s['id']}", json={"action": "stop"}).json()
    assert stopped["status"] == "stopped"
    csv = backend.student.get(f"/sessions/{s['id']}/recording.csv").text
    rows = [ln for ln in csv.splitlines() if not ln.startswith("#")]
    assert len(rows) == stopped["samples"] + 1 >= len(t) + 1
    if backend.name == "board":
        # The run's jitter goes with it: in the session, and in the CSV's preamble.
        link = stopped["link"]
        assert link is not None and link["jitter_p99_s"] is not None and link["missed_deadlines"] >= 0
        assert any(ln.startswith("#") and "loop jitter p50" in ln for ln in csv.splitlines())
        rig = backend.teacher.get(f"/hardware/{backend.rig_id}").json()
        assert rig["in_use"] is False  # a stopped session leaves the rig free
        _assert_safe(backend)
    else:
        assert stopped["link"] is None
    # The code backend's controller drove the run and is still loaded after the stop.
    assert backend.student.get(f"/sessions/{s['id']}/controller").json()["active"] == (backend.name == "code")


def _assert_safe(backend: Backend, timeout_s: float = 3.0) -> None:
    """What the board drives after the server stopped the rig: no motor voltage, the brake released."""
    assert backend.emulator is not None
    deadline = time.monotonic() + timeout_s
    while True:
        out = backend.emulator.outputs()
        if out["motor_v"] == 0 and out["brake_coil_v"] == 0:
            return
        assert time.monotonic() < deadline, out
        time.sleep(0.05)


def test_a_board_session_stops_when_its_page_goes_on_e_stop_and_when_pre_empted(board, sqlite_server, collect_frames,
                                                                        wait_for):
    backend = board
    sid = backend.student.post("/sessions", json={"rig": "fractional", "run": True, "recording": True,
                                                  **backend.extra}).json()["id"]
    url = sqlite_server.stream_url(sid, backend.token)
    asyncio.run(collect_frames(url, seconds=0.5))  # a page watched it, then went

    def status() -> dict:
        return next(x for x in backend.student.get("/sessions").json()["data"] if x["id"] == sid)

    gone = wait_for(lambda: (x := status())["status"] == "stopped" and x, timeout=8)
    assert "no page of yours" in gone["message"] and "motor off" in gone["message"]
    _assert_safe(backend)
    # Run again; the instructor's e-stop stops it at once and says so.
    assert backend.student.patch(f"/sessions/{sid}", json={"action": "run"}).json()["status"] == "running"
    assert backend.teacher.post(f"/hardware/{backend.rig_id}/estop").json()["in_use"] is False
    after = status()
    assert after["status"] == "stopped" and "Emergency stop" in after["message"]
    _assert_safe(backend)
    # An e-stop of a rig nobody drives reaches the board all the same (a connection of its own).
    assert backend.teacher.post(f"/hardware/{backend.rig_id}/estop").status_code == 200
    assert backend.student.post(f"/hardware/{backend.rig_id}/estop").status_code == 403
    # Run again, then the instructor pre-empts: stopped with a message that says so.
    assert backend.student.patch(f"/sessions/{sid}", json={"action": "run"}).json()["status"] == "running"
    rig = backend.teacher.get(f"/hardware/{backend.rig_id}").json()
    assert rig["in_use"] and rig["session"] == sid and rig["link"]["state"]
    backend.teacher.post(f"/hardware/{backend.rig_id}/preempt")
    after = status()
    assert after["status"] == "stopped" and "ended your booking" in after["message"]
    _assert_safe(backend)
    r = backend.student.patch(f"/sessions/{sid}", json={"action": "run"})
    assert r.status_code == 409 and r.json()["error"]["code"] == "not_booked"


def test_a_cable_pulled_mid_run_faults_with_a_message_keeps_the_recording_and_reconnecting_resumes(
        sqlite_server, emulators, request, wait_for):
    emulator = emulators()
    with _backend("board", request, sqlite_server, emulator) as b:
        sid = b.student.post("/sessions", json={"rig": "fractional", "run": True, "recording": True,
                                                **b.extra}).json()["id"]

        def status() -> dict:
            b.student.get(f"/sessions/{sid}")  # a page polling it: not "gone"
            return next(x for x in b.student.get("/sessions").json()["data"] if x["id"] == sid)

        wait_for(lambda: status()["samples"] > 200, timeout=30)
        emulator.pull_cable(replug_after_s=1.5)
        faulted = wait_for(lambda: (x := status())["status"] == "faulted" and x, timeout=10)
        assert "Stopped at t = " in faulted["message"] and "recording up to then is kept" in faulted["message"]
        kept = faulted["samples"]
        rows = [ln for ln in b.student.get(f"/sessions/{sid}/recording.csv").text.splitlines()
                if not ln.startswith("#")]
        assert len(rows) == kept + 1 > 200
        # Plugged back in: Start reconnects, and the recording goes on after what was kept.
        time.sleep(1.5)
        assert b.student.patch(f"/sessions/{sid}", json={"action": "run"}).json()["status"] == "running"
        wait_for(lambda: status()["samples"] > kept + 200, timeout=30)


def test_a_rig_removed_mid_run_stops_its_session_which_keeps_its_recording(board, wait_for):
    sid = board.student.post("/sessions", json={"rig": "fractional", "run": True, "recording": True,
                                                **board.extra}).json()["id"]
    wait_for(lambda: board.student.get(f"/sessions/{sid}").json()["samples"] > 100, timeout=30)
    assert board.teacher.delete(f"/hardware/{board.rig_id}").status_code == 204
    s = board.student.get(f"/sessions/{sid}").json()
    assert s["status"] == "stopped" and "removed this rig" in s["message"] and s["samples"] > 100
    r = board.student.patch(f"/sessions/{sid}", json={"action": "run"})
    assert r.status_code == 409 and "removed" in r.json()["error"]["message"]
    rows = [ln for ln in board.student.get(f"/sessions/{sid}/recording.csv").text.splitlines()
            if not ln.startswith("#")]
    assert len(rows) == s["samples"] + 1


def test_one_board_one_session_even_when_two_start_at_once_and_an_e_stop_while_it_opens(board, wait_for):
    a, b = (board.student.post("/sessions", json={"rig": "fractional", "recording": True, **board.extra}).json()["id"]
            for _ in range(2))
    answers: dict[str, httpx.Response] = {}

    def run(sid: str) -> None:
        answers[sid] = board.student.patch(f"/sessions/{sid}", json={"action": "run"})

    threads = [threading.Thread(target=run, args=(sid,)) for sid in (a, b)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    codes = sorted(r.status_code for r in answers.values())
    assert codes == [200, 409], [r.text for r in answers.values()]
    assert [r.json()["status"] for r in answers.values() if r.status_code == 200] == ["running"]
    for sid in (a, b):
        board.student.patch(f"/sessions/{sid}", json={"action": "stop"})
    # An e-stop while the board is being opened (it takes a second or so) is not lost: the run ends stopped.
    starting = threading.Thread(target=run, args=(a,))
    starting.start()
    time.sleep(0.3)
    assert board.teacher.post(f"/hardware/{board.rig_id}/estop").status_code == 200
    starting.join()
    s = board.student.get(f"/sessions/{a}").json()
    assert s["status"] == "stopped" and "Emergency stop" in s["message"], s["message"]
    _assert_safe(board)
    assert board.teacher.get(f"/hardware/{board.rig_id}").json()["in_use"] is False


def test_cancelling_the_booking_on_now_stops_the_session_it_let_run(board, wait_for):
    sid = board.student.post("/sessions", json={"rig": "fractional", "run": True, "recording": True,
                                                **board.extra}).json()["id"]
    wait_for(lambda: board.student.get(f"/sessions/{sid}").json()["samples"] > 100, timeout=30)
    mine = next(r for r in board.student.get("/hardware").json()["data"] if r["id"] == board.rig_id)
    assert mine["current"]["mine"] and mine["in_use"]
    assert board.student.delete(f"/hardware/{board.rig_id}/bookings/{mine['current']['id']}").status_code == 204
    s = board.student.get(f"/sessions/{sid}").json()
    assert s["status"] == "stopped" and "cancelled" in s["message"]
    _assert_safe(board)


def test_a_window_recorded_on_the_board_is_not_graded_against_a_variant_it_does_not_have(board, wait_for):
    """loadcell_calibration randomises the cell (gain, offset, ringing): a board's cell is its own, so a window
    recorded on it would be graded against a truth it never had. Refused, by name, before any attempt."""
    course = board.student.get("/auth/me").json()["course"]
    assert board.teacher.post("/labs/loadcell_calibration/publish", json={"course": course}).status_code == 200
    r = board.student.post("/sessions", json={"rig": "fractional", "lab": "loadcell_calibration", "run": True,
                                              **board.extra})
    assert r.status_code == 201, r.text
    sid = r.json()["id"]
    wait_for(lambda: board.student.get(f"/sessions/{sid}").json()["samples"] > 300, timeout=30)
    r = board.student.post("/labs/loadcell_calibration/tasks/tap/submissions",
                           json={"session_id": sid, "from_index": 0, "to_index": 200})
    assert r.status_code == 422, r.text
    error = r.json()["error"]
    assert error["field"] == "session_id" and "hardware rig" in error["message"]
    assert "rig.loadcell.gain_error" in error["message"] and "simulator" in error["message"]
    tasks = {t["id"]: t for t in board.student.get("/labs/loadcell_calibration").json()["tasks"]}
    assert tasks["tap"]["attempts_used"] == 0
