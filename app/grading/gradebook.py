"""A course's gradebook (best points per student and task, after overrides), as JSON or CSV."""

from __future__ import annotations

import csv
import io
from collections.abc import Iterable

from sqlalchemy import select
from sqlalchemy.orm import Session

from ..models import LabSheetRecord, Publication, Submission, User
from ..spreadsheet import safe_cell
from . import sheets, trail
from .schemas import GradebookPublic, GradebookRow, GradebookTask


def _effective_points(db: Session, rows: Iterable[Submission]) -> dict[str, tuple[float | None, bool]]:
    """Each submission's (points, whether an override's): the trail's newest entry decides."""
    rows = list(rows)
    found = trail.entries(db, [r.id for r in rows])
    return {r.id: trail.effective(r, found.get(r.id, [])) for r in rows}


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
    best: dict[tuple[int, str], tuple[float, bool]] = {}
    for r in graded:
        key = (r.user_id, f"{r.lab_id}/{r.task_id}")
        p, overridden = points[r.id]
        if p is not None and p > best.get(key, (-1.0, False))[0]:
            best[key] = (p, overridden)
    rows = []
    for s in students:
        found = {f"{t.lab}/{t.task}": best.get((s.id, f"{t.lab}/{t.task}")) for t in tasks}
        cells = {k: None if v is None else v[0] for k, v in found.items()}
        rows.append(GradebookRow(student=s.username, points=cells, total=sum(v for v in cells.values() if v),
                                 overridden=[k for k, v in found.items() if v is not None and v[1]]))
    return GradebookPublic(course=course, tasks=tasks, rows=rows)


def as_csv(book: GradebookPublic) -> str:
    """One row per student: name, then each task's points (empty: not graded), the tasks whose points are an
    instructor's override (``overridden``, space-separated keys: the cells stay numbers), then the total."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    keys = [f"{t.lab}/{t.task}" for t in book.tasks]
    writer.writerow(["student", *map(safe_cell, keys), "overridden", "total"])
    writer.writerow(["max_points", *(f"{t.max_points:g}" for t in book.tasks), "",
                     f"{sum(t.max_points for t in book.tasks):g}"])
    for row in book.rows:
        cells = ["" if row.points[k] is None else f"{row.points[k]:.6g}" for k in keys]
        # Names are letters, digits and . _ @ -: one starting with - or @ must not become a formula. Every
        # text cell goes through the guard (the keys too); the numbers are ours.
        writer.writerow([safe_cell(row.student), *cells, safe_cell(" ".join(row.overridden)), f"{row.total:.6g}"])
    return out.getvalue()
