"""The grading API over real HTTP on SQLite and PostgreSQL, with the server's own worker process."""

from __future__ import annotations

import csv
import importlib.util
import io
import sys
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location("grading_helpers", Path(__file__).with_name("grading_helpers.py"))
H = importlib.util.module_from_spec(_spec)
sys.modules["grading_helpers"] = H
_spec.loader.exec_module(H)

SERVER_SETTINGS = {"grading_workers": 1}


@pytest.fixture(scope="module")
def course(live_server):
    """An instructor and two students of one course, and an unlimited copy of the PID lab published to it."""
    course = f"c-{id(live_server) % 100000}"
    _, teacher = live_server.user_client("instructor", course, "teacher")
    alice, a = live_server.user_client("student", course, "alice")
    bob, b = live_server.user_client("student", course, "bob")
    lab_id, source = H.copy_of("pid_tuning", attempts=3, cooldown_s=0)
    H.upload_and_publish(teacher, source, course)
    yield {"course": course, "teacher": teacher, "alice": (alice, a), "bob": (bob, b), "lab": lab_id,
           "live": live_server}
    for c in (teacher, a, b):
        c.close()


def test_a_student_sees_only_published_labs_with_schema_and_attempts(live_server, course):
    _, a = course["alice"]
    listed = {lab["id"] for lab in a.get("/labs").json()["data"]}
    assert course["lab"] in listed
    _, lone = live_server.user_client("student", "elsewhere", "carol")
    with lone:
        assert course["lab"] not in {lab["id"] for lab in lone.get("/labs").json()["data"]}
        assert lone.get(f"/labs/{course['lab']}").status_code == 404
    lab = a.get(f"/labs/{course['lab']}").json()
    task = next(t for t in lab["tasks"] if t["id"] == "speed_step")
    assert task["attempts"] == 3 and task["attempts_left"] == 3 and task["kind"] == "setup"
    assert task["submission_schema"]["type"] == "object"
    assert lab["fixed"]["controller.kind"] == "pid"
    assert "rig.motor.gain_rad_s_per_v" in lab["randomised"]
    assert "# " in lab["markdown"]


def test_each_run_task_tells_the_bench_its_visible_run_and_nothing_hidden(course):
    """Issue 19: the lab bench opened on the rig's 10 rad/s step at 0.5 s while speed_step grades a 2 rad/s
    step at 0.2 s. Each task with a run says what its visible scenario sets, for the page to put on the bench."""
    alice, a = course["alice"]
    tasks = {t["id"]: t for t in a.get(f"/labs/{course['lab']}").json()["tasks"]}
    speed = tasks["speed_step"]["bench"]
    assert speed["scenario"] == "the 2 rad/s step" and speed["duration_s"] == 4.0
    assert speed["setup"] == {"controller.loop": "velocity", "reference.kind": "step", "reference.amplitude": 2.0,
                              "reference.start_s": 0.2}
    # Her own brake step (her spec, shown on the task) is in the load task's run; an instructor, who has none
    # drawn, reads the sheet's base.
    sheet = _sheet(course)
    spec = {s["name"]: s["value"] for s in tasks["load_step"]["specs"]}
    assert tasks["load_step"]["bench"]["setup"]["load.profile.amplitude"] == spec["load"]
    seen = {t["id"]: t for t in course["teacher"].get(f"/labs/{course['lab']}").json()["tasks"]}
    base = dict(sheet.task("load_step").run.base)
    assert seen["load_step"]["bench"]["setup"]["load.profile.amplitude"] == base["load.profile.amplitude"]
    for task in sheet.tasks:
        bench = tasks[task.id]["bench"]
        if task.run is None:
            assert bench is None, task.id
            continue
        # Never a path the lab locks (her drawn motor) nor a hidden scenario's change (the slowest motor).
        assert not set(bench["setup"]) & sheet.locked_paths(), task.id
        hidden = {(p, v) for sc in task.run.scenarios if sc.hidden for p, v in sc.changes}
        assert not hidden & set(bench["setup"].items()) - set(task.run.base), task.id


def _sheet(course):
    return labs.parse_sheet(H.builtin_source("pid_tuning").replace("id: pid_tuning", f"id: {course['lab']}"))


def _source(course, student, lab_id=None):
    """The server's keyed draw of ``student``'s variant: what ``dynolab lab grade --variant`` is given."""
    return H.server_source(course["live"], lab_id or course["lab"], student)


def test_the_served_grade_is_the_offline_grade_with_checks_and_plots(course):
    """What the worker writes is exactly what ``dynolab lab grade`` gives for that student's variant."""
    alice, a = course["alice"]
    r = H.submit(a, course["lab"], "speed_step", H.PI_SPEED)
    assert r.status_code == 202, r.text
    assert r.json()["status"] == "queued" and r.json()["attempt"] == 1
    graded = H.wait_graded(a, r.json()["id"])
    assert graded["status"] == "graded", graded
    offline = labs.grade(_sheet(course), "speed_step", alice, H.PI_SPEED, variant_source=_source(course, alice))
    # A fast PI, not tuned to alice's own overshoot and rise: it settles and holds on every scenario.
    assert offline.score >= 0.4
    assert graded["score"] == offline.score and graded["points"] == offline.points
    assert graded["max_points"] == 10
    assert [c["value"] for c in graded["checks"]] == [c.value for c in offline.checks]
    names = {c["name"] for c in graded["checks"]}
    assert {"overshoot", "settling", "steady-state error"} <= names
    assert all({"value", "points", "passed", "feedback"} <= set(c) for c in graded["checks"])
    assert graded["plots"] and graded["plots"][0]["t"]
    # Each run's control voltage beside its response, on the same times, inside the amplifier's ±10 V.
    plot = graded["plots"][0]
    assert len(plot["control"]) == len(plot["t"]) and max(abs(u) for u in plot["control"]) <= 10.0
    assert max(abs(u) for u in plot["control"]) > 0.1  # a step asks the motor for something
    assert graded["provenance"]["sheet"] == course["lab"]
    # The student's own parameters stay theirs to measure; their instructor sees the whole provenance.
    assert "variant" not in graded["provenance"] and "seeds" not in graded["provenance"]
    seen = course["teacher"].get(f"/submissions/{r.json()['id']}").json()["provenance"]
    assert seen["variant"]["rig"]["motor"]["gain_rad_s_per_v"] == pytest.approx(
        labs.variant_setup(_sheet(course), alice, _source(course, alice))["rig.motor.gain_rad_s_per_v"])


def test_a_wrong_answer_gets_its_specific_feedback(course):
    _, a = course["alice"]
    r = H.submit(a, course["lab"], "position_step", H.PI_WEAK)
    graded = H.wait_graded(a, r.json()["id"])
    assert graded["status"] == "graded" and graded["score"] < 1.0
    failed = [c for c in graded["checks"] if not c["passed"]]
    assert failed and all(c["feedback"] for c in failed)


def test_idempotency_key_replay_returns_the_same_submission_and_spends_nothing(course):
    _, a = course["alice"]
    before = _used(a, course["lab"], "load_step")
    first = H.submit(a, course["lab"], "load_step", H.PI_SPEED, key="retry-1")
    again = H.submit(a, course["lab"], "load_step", H.PI_SPEED, key="retry-1")
    assert first.status_code == again.status_code == 202
    assert again.json()["id"] == first.json()["id"] and again.json()["replayed"] is True
    assert _used(a, course["lab"], "load_step") == before + 1
    other = H.submit(a, course["lab"], "speed_step", H.PI_SPEED, key="retry-1")
    assert other.status_code == 409 and other.json()["error"]["field"] == "Idempotency-Key"


def _used(client, lab_id, task_id) -> int:
    lab = client.get(f"/labs/{lab_id}").json()
    return next(t for t in lab["tasks"] if t["id"] == task_id)["attempts_used"]


def test_a_malformed_answer_is_422_and_costs_no_attempt(course):
    _, a = course["alice"]
    before = _used(a, course["lab"], "derivative_filter")
    for bad, field in [({"setup": {"controller": {"pid": {"kp": "fast"}}}}, "setup.controller.pid.kp"),
                       ({"setup": {"controller": {"kind": "smc"}}}, "setup.controller.kind"),
                       ({"gains": 1}, "setup")]:
        r = H.submit(a, course["lab"], "derivative_filter", bad)
        assert r.status_code == 422, r.text
        assert r.json()["error"]["code"] == "submission_format"
        assert r.json()["error"]["field"] == field, r.json()
    assert _used(a, course["lab"], "derivative_filter") == before
    student, _ = course["alice"]
    subs = course["teacher"].get(f"/courses/{course['course']}/students/{student}/submissions").json()["data"]
    assert not [s for s in subs if s["task"] == "derivative_filter"]


def test_the_attempt_limit_is_409_with_a_message(course):
    _, b = course["bob"]
    for _i in range(3):
        assert H.submit(b, course["lab"], "derivative_filter", H.PI_KP_KI).status_code == 202
    r = H.submit(b, course["lab"], "derivative_filter", H.PI_KP_KI)
    assert r.status_code == 409 and r.json()["error"]["code"] == "attempts"
    assert "3 attempts" in r.json()["error"]["message"]


def test_a_cooldown_is_429_with_retry_after(live_server, course):
    lab_id, source = H.copy_of("pid_tuning", cooldown_s=600)
    H.upload_and_publish(course["teacher"], source, course["course"])
    _, b = course["bob"]
    assert H.submit(b, lab_id, "speed_step", H.PI_SPEED).status_code == 202
    r = H.submit(b, lab_id, "speed_step", H.PI_SPEED)
    assert r.status_code == 429 and r.json()["error"]["code"] == "cooldown"
    assert 590 <= int(r.headers["Retry-After"]) <= 600


def test_a_student_never_sees_another_students_submissions(course):
    alice, a = course["alice"]
    bob, b = course["bob"]
    mine = H.submit(a, course["lab"], "speed_step", H.PI_SPEED, key="alice-private").json()["id"]
    assert b.get(f"/submissions/{mine}").status_code == 404
    assert b.get(f"/courses/{course['course']}/students/{alice}/submissions").status_code == 403
    own = b.get(f"/courses/{course['course']}/students/{bob}/submissions").json()["data"]
    assert own and all(s["student"] == bob for s in own)
    assert course["teacher"].get(f"/submissions/{mine}").status_code == 200


def test_gradebook_csv_parses_back_with_the_right_numbers_and_overrides_count(course):
    alice, a = course["alice"]
    teacher, lab = course["teacher"], course["lab"]
    sid = H.submit(a, lab, "speed_step", H.PI_SPEED, key="for-the-book").json()["id"]
    H.wait_graded(a, sid)
    # Every submission of the course graded before the book is read.
    for name in (course["alice"][0], course["bob"][0]):
        for s in teacher.get(f"/courses/{course['course']}/students/{name}/submissions").json()["data"]:
            H.wait_graded(teacher, s["id"])
    r = teacher.post(f"/submissions/{sid}/override", json={"points": 7.5, "reason": "late by a minute"})
    assert r.status_code == 200, r.text
    assert r.json()["override"]["reason"] == "late by a minute" and r.json()["points"] == 7.5
    book = teacher.get(f"/courses/{course['course']}/gradebook").json()
    r = teacher.get(f"/courses/{course['course']}/gradebook", params={"format": "csv"})
    assert r.headers["content-type"].startswith("text/csv")
    rows = list(csv.reader(io.StringIO(r.text)))
    header, maxima, body = rows[0], rows[1], rows[2:]
    assert header[0] == "student" and header[-1] == "total" and maxima[0] == "max_points"
    by_student = {row[0]: dict(zip(header, row)) for row in body}
    for row in book["rows"]:
        parsed = by_student[row["student"]]
        for key, points in row["points"].items():
            assert (parsed[key] == "") == (points is None)
            if points is not None:
                assert float(parsed[key]) == pytest.approx(points)
        assert float(parsed["total"]) == pytest.approx(row["total"])
        assert parsed["overridden"].split() == row["overridden"]
    # alice: the reference gains on speed_step several times, one overridden to 7.5 — the best (her variant's
    # offline grade, 7.5 only if that were lower) counts.
    best = max(labs.grade(_sheet(course), "speed_step", alice, H.PI_SPEED,
                          variant_source=_source(course, alice)).points, 7.5)
    assert float(by_student[alice][f"{lab}/speed_step"]) == pytest.approx(best)
    # The override is marked where it is the points that count.
    assert (f"{lab}/speed_step" in by_student[alice]["overridden"].split()) == (best == 7.5)
    assert course["alice"][1].post(f"/submissions/{sid}/override",
                                   json={"points": 10, "reason": "me"}).status_code == 403
    assert teacher.post(f"/submissions/{sid}/override", json={"points": 99, "reason": "too many"}).status_code == 422


def test_an_upload_with_errors_is_422_naming_the_line(course):
    _, source = H.copy_of("pid_tuning")
    broken = source.replace("points: 10\n", "points: lots\n", 1)
    r = course["teacher"].post("/labs", json={"source": broken})
    assert r.status_code == 422, r.text
    err = r.json()["error"]
    line = broken.splitlines().index("    points: lots") + 1
    assert f"line {line}" in err["message"] and "points" in err["field"]
    assert course["alice"][1].post("/labs", json={"source": source}).status_code == 403


def test_a_lab_session_starts_from_the_variant_and_refuses_fixed_settings(course):
    alice, a = course["alice"]
    r = a.post("/sessions", json={"rig": "fractional", "lab": course["lab"]})
    assert r.status_code == 201, r.text
    s = r.json()
    assert s["lab"] == course["lab"]
    variant = labs.variant_setup(_sheet(course), alice, _source(course, alice))
    # The rig is the variant, but its own parameters are what the student is asked to measure: not shown to them,
    # in the session or in the recording's preamble; their instructor sees them.
    assert "rig.motor.gain_rad_s_per_v" in {r.path for r in _sheet(course).randomise}
    assert s["setup"]["rig"]["motor"]["gain_rad_s_per_v"] is None
    assert a.get(f"/sessions/{s['id']}").json()["setup"]["rig"]["motor"]["gain_rad_s_per_v"] is None
    preamble = [ln for ln in a.get(f"/sessions/{s['id']}/recording.csv").text.splitlines() if ln.startswith("#")]
    assert str(round(variant["rig.motor.gain_rad_s_per_v"], 4)) not in "\n".join(preamble)
    seen = course["teacher"].get(f"/sessions/{s['id']}").json()["setup"]["rig"]["motor"]["gain_rad_s_per_v"]
    assert seen == pytest.approx(variant["rig.motor.gain_rad_s_per_v"])
    r = a.patch(f"/sessions/{s['id']}", json={"setup": {"rig": {"sample_period_s": 0.002}}})
    assert r.status_code == 422 and r.json()["error"]["field"] == "rig.sample_period_s"
    r = a.patch(f"/sessions/{s['id']}", json={"setup": {"rig": {"motor": {"gain_rad_s_per_v": 1.0}}}})
    assert r.status_code == 422 and r.json()["error"]["field"] == "rig.motor.gain_rad_s_per_v"
    assert a.patch(f"/sessions/{s['id']}", json={"setup": {"controller": {"pid": {"kp": 3.0}}}}).status_code == 200
    assert a.post("/sessions", json={"rig": "dynamic", "lab": course["lab"]}).status_code == 422
    a.delete(f"/sessions/{s['id']}")


import labs  # noqa: E402


def test_feedback_score_only_hides_the_checks_from_the_student_not_the_instructor(course):
    lab_id, source = H.copy_of("pid_tuning", cooldown_s=0, feedback="score_only")
    H.upload_and_publish(course["teacher"], source, course["course"])
    _, a = course["alice"]
    sid = H.submit(a, lab_id, "speed_step", H.PI_SPEED).json()["id"]
    seen = H.wait_graded(a, sid)
    assert seen["status"] == "graded" and seen["score"] is not None
    assert seen["checks"] is None and seen["plots"] is None
    full = course["teacher"].get(f"/submissions/{sid}").json()
    assert full["checks"] and full["score"] == seen["score"]


def test_an_override_is_held_back_with_the_score_until_the_deadline(course):
    lab_id, source = H.copy_of("pid_tuning", cooldown_s=0, feedback="after_deadline")
    H.upload_and_publish(course["teacher"], source, course["course"], deadline="2031-06-30T17:00:00Z")
    _, a = course["alice"]
    sid = H.submit(a, lab_id, "speed_step", H.PI_SPEED).json()["id"]
    seen = H.wait_graded(a, sid)
    assert seen["score"] is None
    r = course["teacher"].post(f"/submissions/{sid}/override", json={"points": 7.5, "reason": "well argued"})
    assert r.status_code == 200, r.text
    seen = a.get(f"/submissions/{sid}").json()
    assert seen["score"] is None and seen["points"] is None and seen["override"] is None, seen
    assert not seen.get("trail")  # the grade trail is the instructors'
    assert course["teacher"].get(f"/submissions/{sid}").json()["override"]["points"] == 7.5


def test_after_the_deadline_no_submission_is_taken(course):
    lab_id, source = H.copy_of("pid_tuning", cooldown_s=0)
    H.upload_and_publish(course["teacher"], source, course["course"], deadline="2020-01-01T00:00:00Z")
    _, a = course["alice"]
    lab = a.get(f"/labs/{lab_id}").json()
    assert lab["tasks"][0]["deadline"].startswith("2020-01-01")
    r = H.submit(a, lab_id, "speed_step", H.PI_SPEED)
    assert r.status_code == 409 and r.json()["error"]["code"] == "deadline"


def test_replacing_a_sheet_and_regrading_gives_every_submission_the_new_grade(course):
    lab_id, source = H.copy_of("pid_tuning", cooldown_s=0)
    teacher = course["teacher"]
    H.upload_and_publish(teacher, source, course["course"])
    _, a = course["alice"]
    sid = H.submit(a, lab_id, "position_step", H.PI_WEAK).json()["id"]
    before = H.wait_graded(a, sid)
    assert before["score"] < 1.0
    # The instructor finds the position spec too strict for these gains: a settling limit of 10 s.
    fixed = source.replace("band_pct: 5}, at_most: 4.0,", "band_pct: 5}, at_most: 10.0,", 1)
    assert fixed != source
    r = teacher.put(f"/labs/{lab_id}", json={"source": fixed})
    assert r.status_code == 200, r.text
    assert teacher.put(f"/labs/{lab_id}", json={"source": source.replace(lab_id, lab_id + "x")}).status_code == 422
    r = teacher.post(f"/labs/{lab_id}/regrade")
    assert r.status_code == 202 and r.json()["queued"] >= 1
    after = H.wait_graded(a, sid)
    assert after["provenance"]["sheet_sha256"] != before["provenance"]["sheet_sha256"]
    settle_before = next(c for c in before["checks"] if c["name"] == "settling")
    settle_after = next(c for c in after["checks"] if c["name"] == "settling")
    assert settle_after["value"] == settle_before["value"]  # the same run, judged by the new limit
    assert settle_after["high"] == 10.0
    assert a.post(f"/labs/{lab_id}/regrade").status_code == 403
    assert teacher.put("/labs/pid_tuning", json={"source": fixed}).status_code == 403  # built in: not replaced


def test_a_sampling_session_sweeps_the_control_period_but_not_the_motor(course):
    """sampling draws each student's control period (their alias and encoder answers use it), and its first task
    asks them to run at longer and longer periods: the drawn period is where the bench opens, shown and
    settable; the motor they are to measure stays hidden and locked."""
    alice, a = course["alice"]
    lab_id, source = H.copy_of("sampling", attempts=3, cooldown_s=0)
    H.upload_and_publish(course["teacher"], source, course["course"])
    lab = a.get(f"/labs/{lab_id}").json()
    assert "rig.sample_period_s" not in lab["randomised"] and "rig.motor.gain_rad_s_per_v" in lab["randomised"]
    r = a.post("/sessions", json={"rig": "fractional", "lab": lab_id})
    assert r.status_code == 201, r.text
    s = r.json()
    drawn = labs.variant_setup(labs.parse_sheet(source), alice, _source(course, alice, lab_id))
    assert s["setup"]["rig"]["sample_period_s"] == pytest.approx(drawn["rig.sample_period_s"])
    r = a.patch(f"/sessions/{s['id']}", json={"setup": {"rig": {"sample_period_s": 0.05}}})
    assert r.status_code == 200, r.text
    assert r.json()["setup"]["rig"]["sample_period_s"] == 0.05
    r = a.patch(f"/sessions/{s['id']}", json={"setup": {"rig": {"motor": {"time_constant_s": 1.0}}}})
    assert r.status_code == 422 and r.json()["error"]["field"] == "rig.motor.time_constant_s"
    r = a.patch(f"/sessions/{s['id']}", json={"setup": {"rig": {"daq": {"tach_range_v": 10.0}}}})
    assert r.status_code == 422 and r.json()["error"]["field"] == "rig.daq.tach_range_v"  # fixed by the sheet
    a.delete(f"/sessions/{s['id']}")


def test_a_wrong_answer_is_told_it_is_wrong_not_what_is_right(course):
    """sampling's answers are compared with each student's truth: the student's copy of the grade says
    'not within 1.5 % of the true value'; the instructor's keeps the truth and the band."""
    alice, a = course["alice"]
    lab_id, source = H.copy_of("sampling", attempts=3, cooldown_s=0)
    H.upload_and_publish(course["teacher"], source, course["course"])
    r = H.submit(a, lab_id, "longest_period", {"period_s": 0.5})
    assert r.status_code == 202, r.text
    seen = H.wait_graded(a, r.json()["id"])
    (check,) = seen["checks"]
    assert check["passed"] is False and check["target"] is None and check["low"] is None and check["high"] is None
    assert check["value"] == 0.5 and check["feedback"] == "Longest period 0.5 s: not within 1.5 % of the true value"
    truth = labs.grade(labs.parse_sheet(source), "longest_period", alice, {"period_s": 0.5},
                       variant_source=_source(course, alice, lab_id)).checks[0].target
    assert f"{truth:.3g}" not in str(seen)
    full = course["teacher"].get(f"/submissions/{r.json()['id']}").json()
    assert full["checks"][0]["target"] == pytest.approx(truth) and f"{truth:.3g}" in full["checks"][0]["feedback"]


def test_what_was_sent_is_shown_to_its_student_and_instructor_with_units_not_to_another_student(course):
    """The instructor sees the K = 1.2 that was sent, not only what the grader measured; alice sees her own
    setup in her attempt list; bob sees neither."""
    alice, a = course["alice"]
    bob, b = course["bob"]
    teacher = course["teacher"]
    assert teacher.post("/labs/system_id/publish", json={"course": course["course"]}).status_code == 200
    motor = H.submit(a, "system_id", "motor", {"K": 1.2, "tau": {"value": 0.35, "unit": "s"}}).json()["id"]
    lab_id = H.upload_and_publish(teacher, H.copy_of("pid_tuning", cooldown_s=0)[1], course["course"])
    setup = H.submit(a, lab_id, "speed_step", H.PI_SPEED).json()["id"]
    sent = H.wait_graded(a, motor)["answer"]
    assert sent["kind"] == "answer" and sent["raw"] == {"K": 1.2, "tau": {"value": 0.35, "unit": "s"}}
    assert [(v["name"], v["value"], v["unit"]) for v in sent["values"]] == [("K", 1.2, "(rad/s)/V"), ("tau", 0.35, "s")]
    assert sent["values"][0]["label"] == "Motor gain K"
    as_teacher = teacher.get(f"/submissions/{motor}").json()
    assert as_teacher["answer"] == sent and as_teacher["trail"] == []
    assert H.wait_graded(a, motor)["trail"] is None  # the trail is the instructors' record
    listed = a.get(f"/courses/{course['course']}/students/{alice}/submissions").json()["data"]
    mine = next(s for s in listed if s["id"] == setup)
    gains = {v["name"]: v for v in mine["answer"]["values"]}
    assert mine["answer"]["kind"] == "setup" and gains["controller.pid.kp"]["value"] == H.PI_SPEED["setup"][
        "controller"]["pid"]["kp"]
    # A speed loop's gain is volts per rad/s: the unit follows the loop the lab fixes.
    assert gains["controller.pid.kp"]["unit"] == "V/(rad/s)", gains["controller.pid.kp"]
    taught = teacher.get(f"/courses/{course['course']}/students/{alice}/submissions").json()["data"]
    assert next(s for s in taught if s["id"] == setup)["answer"] == mine["answer"]
    for sid in (motor, setup):
        r = b.get(f"/submissions/{sid}")
        assert r.status_code == 404 and "answer" not in r.text
    assert b.get(f"/courses/{course['course']}/students/{alice}/submissions").status_code == 403


def _trail(course, sid):
    return [(e["kind"], e["old_points"], e["new_points"]) for e in course["teacher"].get(f"/submissions/{sid}").json()
            ["trail"]]


def _runs(course, sid):
    from app.models import Submission

    with course["live"].app.state.db.session() as s:
        return s.get(Submission, sid).runs


def test_regrading_one_submission_and_then_its_task_keeps_each_old_grade_in_the_trail(live_server, course):
    lab_id, source = H.copy_of("pid_tuning", cooldown_s=0)
    teacher, c = course["teacher"], course["course"]
    H.upload_and_publish(teacher, source, c)
    alice, a = course["alice"]
    bob, b = course["bob"]
    sid = H.submit(a, lab_id, "position_step", H.PI_WEAK).json()["id"]
    other = H.submit(b, lab_id, "position_step", H.PI_WEAK).json()["id"]
    first, first_other = H.wait_graded(a, sid), H.wait_graded(b, other)
    assert first["points"] < 9.0
    # The instructor overrides alice's grade; the CSV marks it (her only submission: it is her best).
    assert teacher.post(f"/submissions/{sid}/override", json={"points": 9.0, "reason": "generous"}).status_code == 200
    rows = {r[0]: r for r in csv.reader(io.StringIO(teacher.get(f"/courses/{c}/gradebook?format=csv").text))}
    header = rows["student"]
    assert header[-2:] == ["overridden", "total"]
    assert f"{lab_id}/position_step" in rows[alice][header.index("overridden")].split()
    assert f"{lab_id}/position_step" not in rows[bob][header.index("overridden")].split()
    book = {r["student"]: r for r in teacher.get(f"/courses/{c}/gradebook").json()["rows"]}
    assert f"{lab_id}/position_step" in book[alice]["overridden"]

    # Students cannot regrade, nor an instructor of another course see the submission to.
    assert a.post(f"/submissions/{sid}/regrade").status_code == 403
    assert a.post(f"/courses/{c}/labs/{lab_id}/tasks/position_step/regrade").status_code == 403
    _, stranger = live_server.user_client("instructor", "elsewhere", "stranger")
    with stranger:
        assert stranger.post(f"/submissions/{sid}/regrade").status_code == 404
        assert stranger.post(f"/courses/{c}/labs/{lab_id}/tasks/position_step/regrade").status_code == 403
    assert _trail(course, sid) == [("override", first["points"], 9.0)]

    # One submission again: the override's 9 is kept in the trail, the grader's grade counts again.
    r = teacher.post(f"/submissions/{sid}/regrade", json={"reason": "checking the override"})
    assert r.status_code == 202 and r.json() == {"queued": 1}
    again = H.wait_graded(teacher, sid)
    assert again["points"] == first["points"] and again["override"] is None
    assert _trail(course, sid) == [("override", first["points"], 9.0), ("regrade", 9.0, first["points"])]
    assert again["trail"][-1]["reason"] == "checking the override" and again["trail"][-1]["by"]
    assert _runs(course, sid) == 2  # one run graded it again, and posted its grade once
    rows = {r[0]: r for r in csv.reader(io.StringIO(teacher.get(f"/courses/{c}/gradebook?format=csv").text))}
    assert f"{lab_id}/position_step" not in rows[alice][header.index("overridden")].split()

    # The sheet fixed (a settling limit of 10 s), the whole task again: both students', each kept.
    fixed = source.replace("band_pct: 5}, at_most: 4.0,", "band_pct: 5}, at_most: 10.0,", 1)
    assert teacher.put(f"/labs/{lab_id}", json={"source": fixed}).status_code == 200
    r = teacher.post(f"/courses/{c}/labs/{lab_id}/tasks/position_step/regrade")
    assert r.status_code == 202 and r.json() == {"queued": 2}
    after, other_after = H.wait_graded(teacher, sid), H.wait_graded(teacher, other)
    assert next(ch for ch in after["checks"] if ch["name"] == "settling")["high"] == 10.0
    assert _trail(course, sid)[-1] == ("regrade", first["points"], after["points"])
    assert len(_trail(course, sid)) == 3 and _runs(course, sid) == 3
    assert _trail(course, other) == [("regrade", first_other["points"], other_after["points"])]
    assert teacher.post(f"/courses/{c}/labs/{lab_id}/tasks/no_such_task/regrade").status_code == 404
    # What alice reads: her grade, and no trail (the instructor's record).
    assert H.wait_graded(a, sid)["trail"] is None
