"""The grade trail of a submission: every override and every regrade, oldest first, never edited.

A grade's points are the newest entry's: an override sets them; a regrade hands them back to the
grader (its new grade replaces the old one and any override before it). A regrade's entry keeps the
points it replaced; its new points are posted by the one run of the generation it queued that writes
the grade (:func:`post_regrade`, called by :mod:`.jobs` beside that write).
"""

from __future__ import annotations

from collections.abc import Iterable
from datetime import UTC, datetime

from sqlalchemy import select, update
from sqlalchemy.orm import Session

from ..models import GradeOverride, Submission, User, utcnow
from .schemas import GradeChangePublic, OverridePublic


def _aware(value: datetime) -> datetime:
    return value.replace(tzinfo=UTC) if value.tzinfo is None else value


def entries(db: Session, submission_ids: Iterable[str]) -> dict[str, list[GradeOverride]]:
    """Each submission's trail, oldest first (a submission with none is not a key)."""
    ids = list(submission_ids)
    out: dict[str, list[GradeOverride]] = {}
    if ids:
        for e in db.scalars(select(GradeOverride).where(GradeOverride.submission_id.in_(ids))
                            .order_by(GradeOverride.id)):
            out.setdefault(e.submission_id, []).append(e)
    return out


def effective(row: Submission, trail: list[GradeOverride]) -> tuple[float | None, bool]:
    """(the points the submission counts for, whether they are an override's)."""
    last = trail[-1] if trail else None
    if last is not None and last.kind == "override":
        return last.new_points, True
    return row.points, False


def latest_override(db: Session, submission_id: str) -> OverridePublic | None:
    """The override the grade shows now: the newest entry, unless a regrade came after it."""
    found = db.execute(select(GradeOverride, User.username).outerjoin(User, User.id == GradeOverride.instructor_id)
                       .where(GradeOverride.submission_id == submission_id)
                       .order_by(GradeOverride.id.desc()).limit(1)).first()
    if found is None or found[0].kind != "override" or found[0].new_points is None:
        return None
    o, by = found
    return OverridePublic(points=o.new_points, old_points=o.old_points, reason=o.reason, by=by,
                          at=_aware(o.created_at))


def history(db: Session, submission_id: str) -> list[GradeChangePublic]:
    rows = db.execute(select(GradeOverride, User.username).outerjoin(User, User.id == GradeOverride.instructor_id)
                      .where(GradeOverride.submission_id == submission_id).order_by(GradeOverride.id)).all()
    return [GradeChangePublic(kind=e.kind, old_points=e.old_points, new_points=e.new_points, reason=e.reason,
                              by=by, at=_aware(e.created_at)) for e, by in rows]


def record_override(db: Session, instructor: User, row: Submission, points: float, reason: str) -> None:
    old, _ = effective(row, entries(db, [row.id]).get(row.id, []))
    db.add(GradeOverride(submission_id=row.id, instructor_id=instructor.id, kind="override", old_points=old,
                         new_points=points, reason=reason, created_at=utcnow()))


def record_regrade(db: Session, instructor_id: int | None, row: Submission, old_points: float | None,
                   generation: int, reason: str) -> None:
    db.add(GradeOverride(submission_id=row.id, instructor_id=instructor_id, kind="regrade", old_points=old_points,
                         new_points=None, generation=generation, reason=reason, created_at=utcnow()))


def post_regrade(db: Session, submission_id: str, generation: int, points: float | None) -> None:
    """The new grade of the regrade that queued ``generation``, into its entry (a first grade has none)."""
    db.execute(update(GradeOverride).where(GradeOverride.submission_id == submission_id,
                                           GradeOverride.kind == "regrade", GradeOverride.generation == generation,
                                           GradeOverride.new_points.is_(None))
               .values(new_points=points))
