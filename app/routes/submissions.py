"""Submissions: file one (202, graded by a worker), read its grade and what it sent, override or regrade it."""

from __future__ import annotations

import asyncio
from typing import Annotated, Any

from fastapi import APIRouter, Body, Header, Request

from ..deps import CurrentUser, DbSession, Instructor, owned_session
from ..grading import regrades, service
from ..grading.recording import window_recording
from ..grading.schemas import (
    OverrideRequest,
    RegradePublic,
    RegradeRequest,
    SubmissionAccepted,
    SubmissionPublic,
)

router = APIRouter(tags=["submissions"])

IdempotencyKey = Annotated[str | None, Header(alias="Idempotency-Key", max_length=200,
                                              description="A retried POST with the same key returns the first "
                                                          "submission and spends no attempt.")]
ANSWER_EXAMPLES = {
    "setup": {"summary": "A controller setup (pid_tuning/speed_step)",
              "value": {"setup": {"controller": {"pid": {"kp": 12.0, "ki": 50.0, "kd": 0.0}}}}},
    "answer": {"summary": "Answer fields (system_id)", "value": {"K": 12.1, "tau_s": 0.52}},
    "recording": {"summary": "A window of one of your lab sessions' recordings",
                  "value": {"session_id": "3f2a…", "from_index": 1000, "to_index": 4000}},
}


@router.post("/labs/{lab_id}/tasks/{task_id}/submissions", response_model=SubmissionAccepted, status_code=202,
             responses={202: {"description": "Filed and queued; poll GET /submissions/{id}."},
                        429: {"description": "The task's cooldown; Retry-After says when."}})
async def submit(lab_id: str, task_id: str, request: Request, user: CurrentUser,
                 answer: Annotated[Any, Body(openapi_examples=ANSWER_EXAMPLES)],
                 idempotency_key: IdempotencyKey = None) -> SubmissionAccepted:
    """Submit an answer; a malformed one is a 422 and spends no attempt. Graded in the background."""
    app = request.app
    recording = None
    if isinstance(answer, dict) and "session_id" in answer:
        session = owned_session(app.state.live, str(answer["session_id"]), user)
        recording, answer = await asyncio.to_thread(window_recording, session, lab_id, answer, user)

    def file() -> tuple[Any, bool]:
        with app.state.db.session() as db:
            row, replayed = service.submit(db, user, lab_id, task_id, answer, idempotency_key, recording,
                                           key=app.state.settings.variants_key)
            return (row.id, row.status, service.attempt_number(db, row)), replayed

    async with app.state.grading.filing:
        (sid, status, attempt), replayed = await asyncio.to_thread(file)
    if not replayed:
        await app.state.grading.enqueue([sid])
    return SubmissionAccepted(id=sid, status=status, attempt=attempt, replayed=replayed)


@router.get("/submissions/{submission_id}", response_model=SubmissionPublic)
def read_submission(submission_id: str, user: CurrentUser, db: DbSession) -> SubmissionPublic:
    """Status, score 0–1, points, per-check results and plot data — as far as the sheet shows them now."""
    return service.public(db, service.get_submission(db, submission_id, user), user)


@router.post("/submissions/{submission_id}/override", response_model=SubmissionPublic)
def override_grade(submission_id: str, body: OverrideRequest, user: Instructor, db: DbSession) -> SubmissionPublic:
    """Set a submission's points, with a reason (kept in the audit log with the previous points)."""
    row = service.override(db, user, submission_id, body.points, body.reason)
    db.flush()
    return service.public(db, row, user)


@router.post("/submissions/{submission_id}/regrade", response_model=RegradePublic, status_code=202,
             responses={409: {"description": "Not graded yet, or a format error (which spent no attempt)."}})
async def regrade_submission(submission_id: str, user: Instructor, request: Request,
                             body: RegradeRequest | None = None) -> RegradePublic:
    """Grade one submission of your course again with its sheet as it is now; its old grade stays in the trail."""

    def run() -> list[str]:
        with request.app.state.db.session() as db:
            row = service.get_submission(db, submission_id, user)
            return regrades.of_submission(db, user, row, request.app.state.settings.variants_key,
                                          body.reason if body else "")

    ids = await asyncio.to_thread(run)
    await request.app.state.grading.enqueue(ids)
    return RegradePublic(queued=len(ids))
