"""GET /labs/{id}/audit: the instructor's page's audit table, for instructors only, kept by sheet hash."""

from __future__ import annotations

import time

import labs
from labs.audit import audit_sheet


def test_an_instructor_reads_a_labs_audit_and_a_student_may_not(sqlite_server):
    _, teacher = sqlite_server.user_client("instructor", "c-audit", "teacher")
    _, student = sqlite_server.user_client("student", "c-audit", "ann")
    with teacher, student:
        r = teacher.get("/labs/system_id/audit", params={"variants": 10})
        assert r.status_code == 200, r.text
        doc = r.json()
        assert doc["lab"] == "system_id" and doc["variants"] == 10
        motor = doc["tasks"][0]
        assert motor["task"] == "motor" and 0.0 <= motor["guess"]["rate"] <= 1.0
        assert motor["copy"]["n"] == 10 and motor["reference"]["rate"] == 1.0
        assert motor["thresholds"] == {"guess_max": 0.05, "copy_max": 0.05, "reference_min": 1.0,
                                       "honest_min": 0.99}
        # The figures and warnings are the audit's own (not a claim about how the built-in lab is tuned).
        direct = audit_sheet(labs.builtin_sheet("system_id"), variants=10, run_variants=0).tasks[0].to_json()
        for name in ("guess", "copy", "reference", "honest"):
            assert motor[name]["rate"] == direct[name]["rate"], name
        assert motor["warnings"] == direct["warnings"]
        # The second ask is the kept audit: no recomputation.
        t0 = time.perf_counter()
        assert teacher.get("/labs/system_id/audit", params={"variants": 10}).json() == doc
        assert time.perf_counter() - t0 < 1.0
        r = student.get("/labs/system_id/audit")
        assert r.status_code == 403 and r.json()["error"]["code"]
        r = teacher.get("/labs/no_such_lab/audit")
        assert r.status_code == 404 and r.json()["error"]["code"]
        assert teacher.get("/labs/system_id/audit", params={"variants": 1000}).status_code == 422
