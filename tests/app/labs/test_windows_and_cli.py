"""A recording-window answer is read from the student's own lab session; `dynolab submit` and its exit codes."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("grading_helpers", HERE / "grading_helpers.py")
H = importlib.util.module_from_spec(_spec)
sys.modules["grading_helpers"] = H
_spec.loader.exec_module(H)

SERVER_SETTINGS = {"grading_workers": 1}
DYNOLAB = [sys.executable, "-c", "import sys; from app.cli import main; sys.exit(main())"]
ROOT = HERE.parents[2]
#: The tap on the bare housing: the damper off (the lab leaves it to the student: on for the weights).
TAP = {"load": {"profile": {"kind": "step", "amplitude": 3.0, "start_s": 0.02}},
       "rig": {"loadcell": {"noise_n": 0.0, "damper": False}}}


@pytest.fixture(scope="module")
def people(sqlite_server):
    _, teacher = sqlite_server.user_client("instructor", "w1", "t")
    student, s = sqlite_server.user_client("student", "w1", "s")
    _, other = sqlite_server.user_client("student", "w1", "o")
    for lab in ("loadcell_calibration", "pid_tuning"):
        assert teacher.post(f"/labs/{lab}/publish", json={"course": "w1"}).status_code == 200
    yield {"teacher": teacher, "student": (student, s), "other": other}
    for c in (teacher, s, other):
        c.close()


def _recorded(client, wait_for, samples: int, **body) -> dict:
    r = client.post("/sessions", json={"rig": "fractional", **body})
    assert r.status_code == 201, r.text
    sid = r.json()["id"]
    assert client.patch(f"/sessions/{sid}", json={"setup": TAP, "action": "run"}).status_code == 200
    wait_for(lambda: client.get(f"/sessions/{sid}").json()["samples"] >= samples, timeout=30)
    assert client.patch(f"/sessions/{sid}", json={"action": "stop"}).status_code == 200
    return client.get(f"/sessions/{sid}").json()


def test_a_tap_window_of_the_students_lab_session_is_graded_from_the_servers_recording(people, wait_for):
    _, s = people["student"]
    session = _recorded(s, wait_for, 4000, lab="loadcell_calibration")
    window = {"session_id": session["id"], "from_index": 200, "to_index": 3000}
    r = H.submit(s, "loadcell_calibration", "tap", window)
    assert r.status_code == 202, r.text
    graded = H.wait_graded(s, r.json()["id"])
    assert graded["status"] == "graded", graded
    seen = graded["checks"][0]
    # The student reads the verdict: their cell's natural frequency is the next task's answer, so neither
    # the ring frequency the grader measured nor the truth is in their copy.
    assert seen["passed"] and seen["value"] is None and seen["target"] is None
    assert seen["feedback"] == "Ring frequency: within 3 % of the true value"
    # What was sent comes back as the window it named, with the times the server read at its first and last
    # samples (the recording's own t, evenly sampled from 0: samples 200 and 2999).
    sent = graded["answer"]["window"]
    assert {k: sent[k] for k in window} == window and graded["answer"]["kind"] == "recording"
    assert 0 < sent["start_s"] < sent["end_s"] and sent["end_s"] / sent["start_s"] == pytest.approx(2999 / 200)
    # The instructor's copy: the ringing measured in the window is the student's own cell's (the grader's
    # truth) within the 3 % asked.
    ring = people["teacher"].get(f"/submissions/{r.json()['id']}").json()["checks"][0]
    assert ring["passed"] and ring["value"] == pytest.approx(ring["target"], rel=0.03)


def test_a_window_that_is_not_from_a_lab_session_or_not_the_students_is_refused(people, wait_for):
    _, s = people["student"]
    plain = _recorded(s, wait_for, 500)
    r = H.submit(s, "loadcell_calibration", "tap", {"session_id": plain["id"], "from_index": 0, "to_index": 400})
    assert r.status_code == 422 and r.json()["error"]["field"] == "session_id"
    lab = s.post("/sessions", json={"rig": "fractional", "lab": "loadcell_calibration"}).json()
    r = H.submit(people["other"], "loadcell_calibration", "tap",
                 {"session_id": lab["id"], "from_index": 0, "to_index": 1})
    assert r.status_code == 404  # another student's session does not exist, for them
    r = H.submit(s, "loadcell_calibration", "tap", {"session_id": lab["id"], "from_index": 0, "to_index": 10})
    assert r.status_code == 422 and r.json()["error"]["field"] == "to_index"  # nothing recorded yet


def test_a_window_across_a_setup_change_is_refused(people, wait_for):
    _, s = people["student"]
    session = _recorded(s, wait_for, 1000, lab="loadcell_calibration")
    sid = session["id"]
    changed = {"load": {"profile": {"amplitude": 2.0}}}
    assert s.patch(f"/sessions/{sid}", json={"setup": changed, "action": "run"}).status_code == 200
    wait_for(lambda: s.get(f"/sessions/{sid}").json()["samples"] >= session["samples"] + 500, timeout=30)
    s.patch(f"/sessions/{sid}", json={"action": "stop"})
    r = H.submit(s, "loadcell_calibration", "tap",
                 {"session_id": sid, "from_index": 100, "to_index": session["samples"] + 200})
    assert r.status_code == 422 and r.json()["error"]["field"] == "to_index"
    assert "setup changed" in r.json()["error"]["message"]


def test_a_lab_session_records_from_its_start_and_a_window_where_record_was_off_is_refused(people, wait_for):
    _, s = people["student"]
    session = _recorded(s, wait_for, 1000, lab="loadcell_calibration")
    assert session["recording"] is True and session["recorded_samples"] == session["samples"]
    sid = session["id"]
    off_at = s.patch(f"/sessions/{sid}", json={"recording": False, "action": "run"}).json()["samples"]
    wait_for(lambda: s.get(f"/sessions/{sid}").json()["samples"] >= off_at + 500, timeout=30)
    s.patch(f"/sessions/{sid}", json={"action": "stop"})
    used = lambda: next(t for t in s.get("/labs/loadcell_calibration").json()["tasks"]  # noqa: E731
                        if t["id"] == "tap")["attempts_used"]
    before = used()
    r = H.submit(s, "loadcell_calibration", "tap", {"session_id": sid, "from_index": off_at - 200,
                                                    "to_index": off_at + 300})
    assert r.status_code == 422 and r.json()["error"]["field"] == "from_index", r.text
    assert "not all recorded" in r.json()["error"]["message"] and "Record was off" in r.json()["error"]["message"]
    assert used() == before  # a window the server never kept costs no attempt


def _submit_cli(server, token: str, answer_file: Path, task: str = "position_step") -> subprocess.CompletedProcess:
    return subprocess.run([*DYNOLAB, "submit", "--server", server.base_url, "--token", token, "--lab", "pid_tuning",
                           "--task", task, str(answer_file)], capture_output=True, text=True, cwd=ROOT,
                          timeout=120)


def test_dynolab_submit_waits_prints_the_grade_and_says_how_it_went(sqlite_server, people, tmp_path):
    student, _ = people["student"]
    token = sqlite_server.token(student)
    good = tmp_path / "good.json"
    good.write_text(json.dumps(H.PI_SPEED))
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"setup": {"controller": {"pid": {"kp": -1e9}}}}))
    began = time.monotonic()
    done = _submit_cli(sqlite_server, token, good)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "pid_tuning/position_step attempt 1: graded" in done.stdout and "points" in done.stdout
    assert "[pass]" in done.stdout or "[FAIL]" in done.stdout
    refused = _submit_cli(sqlite_server, token, bad)
    assert refused.returncode == 3 and "format error" in refused.stderr and "no attempt spent" in refused.stderr
    unknown = subprocess.run([*DYNOLAB, "submit", "--server", sqlite_server.base_url, "--token", "nope", "--lab",
                              "pid_tuning", "--task", "position_step", str(good)], capture_output=True, text=True,
                             cwd=ROOT, timeout=60)
    assert unknown.returncode == 4 and "401" in unknown.stderr
    assert time.monotonic() - began < 110
