"""Grading again after a sheet is fixed: one submission, a task's, or a lab's, in the instructor's course.

Each one goes back to the queue as the submit path's does (status queued, a new generation, so a run
from before cannot write over the new grade), on the student's variant as the sheet now draws it, and
its grade trail keeps the grade it had (:mod:`.trail`).
"""

from __future__ import annotations

from sqlalchemy import select, update
from sqlalchemy.orm import Session

import labs

from ..errors import Conflict, Forbidden, NotFound
from ..models import LabSheetRecord, Submission, User
from . import sheets, trail

#: What can be graded again: a grade, or our own failure. A format error spent no attempt; graded, it would.
REGRADABLE = ("graded", "error")


def _regradable(row: Submission) -> bool:
    return row.status in REGRADABLE and row.error_kind != "format"


def _course_rows(db: Session, lab_id: str, course_id: int | None, task_id: str | None = None) -> list[Submission]:
    query = select(Submission).where(Submission.lab_id == lab_id, Submission.course_id == course_id,
                                     Submission.status.in_(REGRADABLE),
                                     (Submission.error_kind.is_(None)) | (Submission.error_kind != "format"))
    if task_id is not None:
        query = query.where(Submission.task_id == task_id)
    return list(db.scalars(query.order_by(Submission.created_at)))


def _requeue(db: Session, instructor: User, rows: list[Submission], key: bytes, reason: str) -> list[str]:
    """Queue ``rows`` (all of one lab) again, each with its trail entry; their ids."""
    if not rows:
        return []
    record = db.get(LabSheetRecord, rows[0].lab_id)
    if record is None:
        raise NotFound(f"No lab {rows[0].lab_id}.")
    sheet = sheets.sheet_of(record)
    said = reason.strip() or f"Regraded on sheet version {record.version} ({record.sha256[:12]})."
    names = dict(db.execute(select(User.id, User.username).where(User.id.in_({r.user_id for r in rows}))).all())
    sources = {cid: sheets.variant_source(db, key, record.id, cid) for cid in {r.course_id for r in rows}}
    found = trail.entries(db, [r.id for r in rows])
    for row in rows:
        old, _ = trail.effective(row, found.get(row.id, []))
        # The bump in the database: two regrades at once each get a generation of their own.
        db.execute(update(Submission).where(Submission.id == row.id)
                   .values(status="queued", generation=Submission.generation + 1, lease_until=None, worker=None,
                           sheet_version=record.version, sheet_sha256=record.sha256,
                           variant=labs.draw_variant(sheet, names[row.user_id], sources[row.course_id])))
        generation = db.scalar(select(Submission.generation).where(Submission.id == row.id))
        trail.record_regrade(db, instructor.id, row, old, int(generation or 0), said)
    db.flush()
    return [r.id for r in rows]


def of_submission(db: Session, instructor: User, submission: Submission, key: bytes, reason: str = "") -> list[str]:
    if not instructor.is_instructor or instructor.course_id is None or submission.course_id != instructor.course_id:
        raise Forbidden("Only an instructor of the submission's course may regrade it.")
    if not _regradable(submission):
        raise Conflict(f"Submission {submission.id} is {submission.status}"
                       f"{' (a format error, which spent no attempt)' if submission.error_kind == 'format' else ''}; "
                       f"only a graded one, or one our grader failed on, is graded again.", code="not_regradable")
    return _requeue(db, instructor, [submission], key, reason)


def of_task(db: Session, instructor: User, course_id: int, lab_id: str, task_id: str, key: bytes,
            reason: str = "") -> list[str]:
    sheet = sheets.sheet_of(sheets.get_record(db, lab_id))
    if task_id not in {t.id for t in sheet.tasks}:
        raise NotFound(f"Lab {lab_id} has no task {task_id}.")
    return _requeue(db, instructor, _course_rows(db, lab_id, course_id, task_id), key, reason)


def of_lab(db: Session, instructor: User, lab_id: str, key: bytes, reason: str = "") -> list[str]:
    """Every regradable submission of the lab in the instructor's course."""
    sheets.get_record(db, lab_id)
    return _requeue(db, instructor, _course_rows(db, lab_id, instructor.course_id), key, reason)
