"""A course's gradebook (best points per student and task, after overrides), as JSON or CSV, and regrading."""

from __future__ import annotations

import csv
import io
from collections.abc import Iterable

from sqlalchemy import select, update
from sqlalchemy.orm import Session

import labs

from ..models import GradeOverride, LabSheetRecord, Publication, Submission, User
from . import sheets
from .schemas import GradebookPublic, GradebookRow, GradebookTask


def _effective_points(db: Session, rows: Iterable[Submission]) -> dict[str, float | None]:
    """Each submission's points, an override's where there is one (the newest)."""
    rows = list(rows)
    points: dict[str, float | None] = {r.id: r.points for r in rows}
    if rows:
        for o in db.scalars(select(GradeOverride).where(GradeOverride.submission_id.in_(list(points)))
                            .order_by(GradeOverride.id)):
            points[o.submission_id] = o.new_points
    return points


def gradebook(db: Session, course_id: int, course: str) -> GradebookPublic:
    lab_ids = list(db.scalars(select(Publication.lab_id).where(Publication.course_id == course_id)
                              .order_by(Publication.lab_id)))
    tasks: list[GradebookTask] = []
    for lab_id in lab_ids:
        record = db.get(LabSheetRecord, lab_id)
        if record is not None:
            tasks += [GradebookTask(lab=lab_id, task=t.id, max_points=t.points) for t in sheets.sheet_of(record).tasks]
    members = (User.course_id == course_id, User.role == "student", User.removed_at.is_(None))
    students = list(db.scalars(select(User).where(*members).order_by(User.username)))
    graded = list(db.scalars(select(Submission).where(Submission.course_id == course_id,
                                                      Submission.status == "graded")))
    points = _effective_points(db, graded)
    best: dict[tuple[int, str], float] = {}
    for r in graded:
        key = (r.user_id, f"{r.lab_id}/{r.task_id}")
        p = points[r.id]
        if p is not None and p > best.get(key, -1.0):
            best[key] = p
    rows = []
    for s in students:
        cells = {f"{t.lab}/{t.task}": best.get((s.id, f"{t.lab}/{t.task}")) for t in tasks}
        rows.append(GradebookRow(student=s.username, points=cells, total=sum(v for v in cells.values() if v)))
    return GradebookPublic(course=course, tasks=tasks, rows=rows)


def as_csv(book: GradebookPublic) -> str:
    """One row per student: name, then each task's points (empty: not graded), then the total."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    keys = [f"{t.lab}/{t.task}" for t in book.tasks]
    writer.writerow(["student", *keys, "total"])
    writer.writerow(["max_points", *(f"{t.max_points:g}" for t in book.tasks),
                     f"{sum(t.max_points for t in book.tasks):g}"])
    for row in book.rows:
        cells = ["" if row.points[k] is None else f"{row.points[k]:.6g}" for k in keys]
        # Names are letters, digits and . _ @ -: one starting with - or @ must not become a formula.
        name = "'" + row.student if row.student.startswith(("-", "@", "=", "+")) else row.student
        writer.writerow([name, *cells, f"{row.total:.6g}"])
    return out.getvalue()


def regrade(db: Session, lab_id: str, course_id: int | None, key: bytes) -> list[str]:
    """Queue every graded (or failed by us) submission of the lab in the course again; the new generation's
    grade is the one written, on each student's variant as the sheet now draws it (recorded again)."""
    rows = list(db.execute(select(Submission.id, User.username).join(User, User.id == Submission.user_id).where(
        Submission.lab_id == lab_id, Submission.course_id == course_id, Submission.status.in_(("graded", "error")),
        (Submission.error_kind.is_(None)) | (Submission.error_kind != "format"))).all())
    if rows:
        record = sheets.get_record(db, lab_id)
        sheet = sheets.sheet_of(record)
        source = sheets.variant_source(db, key, lab_id, course_id)
        for sid, username in rows:
            db.execute(update(Submission).where(Submission.id == sid)
                       .values(status="queued", generation=Submission.generation + 1, lease_until=None, worker=None,
                               sheet_version=record.version, sheet_sha256=record.sha256,
                               variant=labs.draw_variant(sheet, username, source)))
    return [sid for sid, _ in rows]
