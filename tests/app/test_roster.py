"""An instructor keeps the course's roster: a new password for a student who forgot theirs, and a student
taken off the course — who can no longer log in, leaves the gradebook, and whose work is kept."""

from __future__ import annotations

import uuid

NEW_PASSWORD = "a-brand-new-password"


def test_a_student_who_forgot_their_password_gets_a_new_one_and_their_old_logins_end(live_server):
    course = f"r-{uuid.uuid4().hex[:6]}"
    _, teacher = live_server.user_client("instructor", course, "t")
    student = live_server.add_user("forgot", "student", course)
    old = live_server.bearer(student)
    with teacher, live_server.client() as c:
        r = teacher.put(f"/users/{student}/password", json={"password": NEW_PASSWORD})
        assert r.status_code == 204, r.text
        assert c.get("/auth/me", headers=old).status_code == 401  # the login from before the reset is over
        assert c.post("/auth/token", data={"username": student, "password": live_server.password}).status_code == 401
        r = c.post("/auth/token", data={"username": student, "password": NEW_PASSWORD})
        assert r.status_code == 200
        # A too-short password is a 422 naming the field; nothing changes.
        r = teacher.put(f"/users/{student}/password", json={"password": "short"})
        assert r.status_code == 422 and r.json()["error"]["field"] == "password"
        assert c.post("/auth/token", data={"username": student, "password": NEW_PASSWORD}).status_code == 200


def test_only_the_students_own_instructor_resets_or_removes_them(live_server):
    course = f"r-{uuid.uuid4().hex[:6]}"
    student = live_server.add_user("mine", "student", course)
    _, other_teacher = live_server.user_client("instructor", f"other-{course}", "t")
    _, classmate = live_server.user_client("student", course, "s")
    with other_teacher, classmate:
        # Another course's instructor: not found (a course is not a directory of everyone's names).
        assert other_teacher.put(f"/users/{student}/password", json={"password": NEW_PASSWORD}).status_code == 404
        assert other_teacher.delete(f"/users/{student}").status_code == 404
        # A student: not theirs to do.
        assert classmate.put(f"/users/{student}/password", json={"password": NEW_PASSWORD}).status_code == 403
        assert classmate.delete(f"/users/{student}").status_code == 403
    with live_server.client() as c:
        assert c.post("/auth/token", data={"username": student, "password": live_server.password}).status_code == 200


def test_a_student_taken_off_the_course_cannot_log_in_leaves_the_gradebook_and_is_marked_not_deleted(live_server):
    course = f"r-{uuid.uuid4().hex[:6]}"
    _, teacher = live_server.user_client("instructor", course, "t")
    leaving = live_server.add_user("leaving", "student", course)
    staying = live_server.add_user("staying", "student", course)
    login = live_server.bearer(leaving)
    with teacher, live_server.client() as c:
        r = teacher.delete(f"/users/{leaving}")
        assert r.status_code == 200 and r.json()["removed_at"] is not None
        assert teacher.delete(f"/users/{leaving}").json()["removed_at"] == r.json()["removed_at"]  # said twice: once
        assert c.get("/auth/me", headers=login).status_code == 401
        r = c.post("/auth/token", data={"username": leaving, "password": live_server.password})
        assert r.status_code == 401  # as a wrong password reads: nothing said of who exists
        roster = {m["username"]: m for m in teacher.get("/users").json()["data"]}
        assert roster[leaving]["removed_at"] is not None and roster[staying]["removed_at"] is None
        book = teacher.get(f"/courses/{course}/gradebook").json()
        assert [row["student"] for row in book["rows"]] == [staying]
        # Their name stays theirs: adding it again is a conflict, not a second account.
        r = teacher.post("/users", json={"username": leaving, "password": NEW_PASSWORD, "role": "student"})
        assert r.status_code == 409
