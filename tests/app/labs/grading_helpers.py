"""Shared by the grading tests: publishing, submitting and waiting for a grade over real HTTP."""

from __future__ import annotations

import time
import uuid
from pathlib import Path
from typing import Any

import httpx

import labs
from labs.builtin.pid_tuning import reference as pid_reference

#: A fast PI for the speed loop (not any student's spec): it settles and holds, so it earns those checks.
PI_SPEED = {"setup": {"controller": {"pid": pid_reference.PI_SPEED}}}
#: Its Kp and Ki only, for the derivative_filter task, which sets Kd from the student's spec (a setup naming
#: Kd there is a 422).
PI_KP_KI = {"setup": {"controller": {"pid": {k: pid_reference.PI_SPEED[k] for k in ("kp", "ki")}}}}
# Too little gain: slow and with a steady-state error, so it loses the settling and error checks.
PI_WEAK = {"setup": {"controller": {"pid": {"kp": 0.05, "ki": 0.0, "kd": 0.0}}}}


def builtin_source(lab_id: str) -> str:
    return Path(labs.builtin_sheet(lab_id).file).read_text(encoding="utf-8")


def copy_of(lab_id: str, *, attempts: int | None = None, cooldown_s: float | None = None,
            feedback: str | None = None) -> tuple[str, str]:
    """(new id, source) of a built-in sheet under a fresh id, with its tasks' limits changed."""
    new_id = f"{lab_id}_{uuid.uuid4().hex[:6]}"
    text = builtin_source(lab_id).replace(f"id: {lab_id}\n", f"id: {new_id}\n", 1)
    lines = []
    for line in text.splitlines(keepends=True):
        stripped = line.strip()
        indent = line[:len(line) - len(line.lstrip())]
        if attempts is not None and stripped.startswith("attempts:"):
            line = f"{indent}attempts: {attempts}\n"
        elif cooldown_s is not None and stripped.startswith("cooldown_s:"):
            continue  # set on every task below, those without one too (a code task's default is not 0)
        elif feedback is not None and stripped.startswith("feedback: ") and not stripped.startswith("feedback: \""):
            line = f"{indent}feedback: {feedback}\n"
        lines.append(line)
        if cooldown_s is not None and line.startswith("  - id: "):
            lines.append(f"    cooldown_s: {cooldown_s}\n")
    source = "".join(lines)
    assert labs.parse_sheet(source).id == new_id
    return new_id, source


def upload_and_publish(instructor: httpx.Client, source: str, course: str = "c1",
                       deadline: str | None = None) -> str:
    r = instructor.post("/labs", json={"source": source})
    assert r.status_code == 201, r.text
    lab_id = r.json()["id"]
    r = instructor.post(f"/labs/{lab_id}/publish", json={"course": course, "deadline": deadline})
    assert r.status_code == 200, r.text
    return lab_id


def submit(client: httpx.Client, lab_id: str, task_id: str, answer: Any, key: str | None = None) -> httpx.Response:
    headers = {"Idempotency-Key": key} if key else {}
    return client.post(f"/labs/{lab_id}/tasks/{task_id}/submissions", json=answer, headers=headers)


def wait_graded(client: httpx.Client, submission_id: str, timeout_s: float = 90.0) -> dict[str, Any]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        r = client.get(f"/submissions/{submission_id}")
        assert r.status_code == 200, r.text
        body = r.json()
        if body["status"] in ("graded", "error"):
            return body
        time.sleep(0.1)
    raise AssertionError(f"submission {submission_id} not graded in {timeout_s} s: {body}")


def server_source(live: Any, lab_id: str, username: str) -> labs.KeyedSource:
    """The server's keyed draw for ``username`` in lab ``lab_id`` (what their bench runs and the grader knows)."""
    from sqlalchemy import select

    from app.grading import sheets
    from app.models import User

    with live.app.state.db.session() as db:
        course_id = db.scalar(select(User.course_id).where(User.username == username))
        return sheets.variant_source(db, live.settings.variants_key, lab_id, course_id)
