"""A code submission over real HTTP: filed by the POST, graded by the server's own worker process in the
sandbox, the grade the offline grade; a syntax error costs no attempt, an oversized one is a 422."""

from __future__ import annotations

from pathlib import Path

import pytest

import labs
import sandbox
from labs.builtin.pid_tuning import reference
from labs.builtin.pid_tuning.reference import PI_CODE
from tests.conftest import load_helper, require_sandbox

H = load_helper("grading_helpers", Path(__file__).with_name("grading_helpers.py"))

SERVER_SETTINGS = {"grading_workers": 1}


@pytest.fixture(scope="module")
def course(sqlite_server):
    require_sandbox()
    course = f"code-{id(sqlite_server) % 100000}"
    _, teacher = sqlite_server.user_client("instructor", course, "teacher")
    alice, a = sqlite_server.user_client("student", course, "alice")
    lab_id, source = H.copy_of("pid_tuning", attempts=3, cooldown_s=0)
    H.upload_and_publish(teacher, source, course)
    yield {"teacher": teacher, "alice": (alice, a), "lab": lab_id, "source": source, "live": sqlite_server,
           "course": course}
    teacher.close()
    a.close()


def _attempts_used(client, lab_id: str) -> int:
    lab = client.get(f"/labs/{lab_id}").json()
    return next(t for t in lab["tasks"] if t["id"] == "speed_code")["attempts_used"]


def test_code_is_graded_by_the_worker_in_the_sandbox_as_offline(course):
    alice, a = course["alice"]
    lab = a.get(f"/labs/{course['lab']}").json()
    task = next(t for t in lab["tasks"] if t["id"] == "speed_code")
    assert task["kind"] == "code" and task["submission_schema"]["properties"]["code"]["x-class"] == "Controller"
    # Her own design: the reference's, for her motor and her spec as the server draws them (a fixed PI meets
    # another student's spec, not hers, since pid_tuning v4).
    sheet, source = labs.parse_sheet(course["source"]), H.server_source(course["live"], course["lab"], alice)
    mine = reference.on_bench("speed_code", labs.variant_setup(sheet, alice, source),
                              labs.task_specs(sheet, sheet.task("speed_code"), alice, source))
    code = mine["code"] + "print('hello from my controller')\n"
    r = H.submit(a, course["lab"], "speed_code", {"code": code})
    assert r.status_code == 202, r.text
    graded = H.wait_graded(a, r.json()["id"])
    assert graded["status"] == "graded", graded
    offline = labs.grade(sheet, "speed_code", alice, {"code": code}, variant_source=source)
    # The worker's grade is the offline one, check for check; the reference meets its student's spec on every
    # variant (tests/labs/builtin/test_pid_spec.py), this freshly named student's too.
    assert graded["score"] == offline.score == 1.0
    assert [c["value"] for c in graded["checks"]] == [c.value for c in offline.checks]
    assert graded["output"].strip() == "hello from my controller"
    assert graded["fault"] is None and graded["plots"]


def test_a_syntax_error_is_reported_with_its_line_and_costs_no_attempt(course):
    _, a = course["alice"]
    before = _attempts_used(a, course["lab"])
    r = H.submit(a, course["lab"], "speed_code", {"code": PI_CODE.replace("def step(self, t, m):",
                                                                           "def step(self, t, m)")})
    assert r.status_code == 202, r.text  # the server does not touch the code: the sandbox finds the error
    done = H.wait_graded(a, r.json()["id"])
    assert done["status"] == "error" and done["error"]["code"] == "submission_format"
    assert done["error"]["field"] == "code" and "SyntaxError (line 12)" in done["error"]["message"]
    assert _attempts_used(a, course["lab"]) == before


def test_a_syntax_error_is_not_numbered_as_an_attempt_and_the_next_one_is(course):
    """Issue 19: a syntax error was listed as "Attempt 1 · error" and the next real one as "Attempt 2" while
    the page said 9 of 10 attempts were left. The numbers count spent attempts only."""
    alice, a = course["alice"]
    before = _attempts_used(a, course["lab"])
    typo = H.submit(a, course["lab"], "speed_code", {"code": PI_CODE.replace("return u", "return u +")})
    assert typo.status_code == 202, typo.text
    assert H.wait_graded(a, typo.json()["id"])["attempt"] is None
    real = H.submit(a, course["lab"], "speed_code", {"code": PI_CODE})
    assert real.status_code == 202 and real.json()["attempt"] == before + 1, real.text
    H.wait_graded(a, real.json()["id"])
    listed = course["teacher"].get(f"/courses/{course['course']}/students/{alice}/submissions").json()["data"]
    mine = {s["id"]: s["attempt"] for s in listed if s["task"] == "speed_code"}
    assert mine[typo.json()["id"]] is None and mine[real.json()["id"]] == before + 1
    assert sorted(n for n in mine.values() if n is not None) == list(range(1, _attempts_used(a, course["lab"]) + 1))


def test_a_runtime_fault_is_graded_with_the_students_own_traceback(course):
    _, a = course["alice"]
    bad = PI_CODE.replace("return u", "return u / (t - t)")
    r = H.submit(a, course["lab"], "speed_code", {"code": bad})
    graded = H.wait_graded(a, r.json()["id"])
    assert graded["status"] == "graded" and graded["score"] == 0.0
    assert graded["fault"]["kind"] == "exception" and graded["fault"]["line"] == 18
    assert any("ZeroDivisionError" in line for line in graded["fault"]["traceback"])
    assert all("Your controller stopped" in c["feedback"] for c in graded["checks"])


def test_oversized_or_malformed_code_is_a_422_at_the_post(course):
    _, a = course["alice"]
    for answer in ({"code": "#" * (sandbox.MAX_CODE_BYTES + 1)}, {"code": 42}, {"source": PI_CODE}):
        r = H.submit(a, course["lab"], "speed_code", answer)
        assert r.status_code == 422, r.text
        assert r.json()["error"]["field"] == "code"
