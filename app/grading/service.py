"""What the grading routes do, synchronously (routes call it in a thread): who may see a lab or a
submission, the attempt limit and cooldown, the Idempotency-Key, and how a grade is shown."""

from __future__ import annotations

import uuid
from datetime import UTC, datetime, timedelta
from typing import Any

from sqlalchemy import delete, func, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

import labs

from ..errors import Conflict, Forbidden, InvalidInput, NotFound, TooManyRequests
from ..models import (
    Course,
    LabSheetRecord,
    Publication,
    Submission,
    User,
    VariantRecord,
    new_salt,
    utcnow,
)
from . import sheets, trail
from .formats import check_format
from .schemas import (
    BenchRunPublic,
    CheckPublic,
    LabPublic,
    LabSummary,
    PublicationPublic,
    SpecPublic,
    SubmissionPublic,
    TaskPublic,
)
from .sent import sent


def aware(value: datetime | None) -> datetime | None:
    return value.replace(tzinfo=UTC) if value is not None and value.tzinfo is None else value


def _publications(db: Session, lab_id: str, course_id: int | None = None) -> list[tuple[Publication, str]]:
    query = select(Publication, Course.name).join(Course, Course.id == Publication.course_id) \
        .where(Publication.lab_id == lab_id)
    if course_id is not None:
        query = query.where(Publication.course_id == course_id)
    return [(p, name) for p, name in db.execute(query.order_by(Course.name)).all()]


def publication_for(db: Session, lab_id: str, user: User) -> Publication | None:
    if user.course_id is None:
        return None
    return db.scalar(select(Publication).where(Publication.lab_id == lab_id, Publication.course_id == user.course_id))


def visible_record(db: Session, lab_id: str, user: User) -> LabSheetRecord:
    """The lab if ``user`` may see it: instructors see every lab, students those published to their course."""
    record = db.get(LabSheetRecord, lab_id)
    if record is None or (not user.is_instructor and publication_for(db, lab_id, user) is None):
        raise NotFound(f"No lab {lab_id}.")
    return record


def summary(db: Session, record: LabSheetRecord, user: User) -> LabSummary:
    pubs = _publications(db, record.id, None if user.is_instructor else user.course_id)
    return LabSummary(id=record.id, title=record.title, version=record.version, rig=record.rig,
                      builtin=record.builtin,
                      publications=[PublicationPublic(course=name, deadline=aware(p.deadline),
                                                      published_at=aware(p.published_at))
                                    for p, name in pubs])


def list_labs(db: Session, user: User) -> list[LabSummary]:
    records = sheets.select_records(db)
    if not user.is_instructor:
        published = set(db.scalars(select(Publication.lab_id).where(Publication.course_id == user.course_id)))
        records = [r for r in records if r.id in published]
    return [summary(db, r, user) for r in records]


def deadline_of(task: labs.Task, publication: Publication | None) -> datetime | None:
    """The task's own deadline, else the course's for the lab."""
    return aware(task.deadline) or (aware(publication.deadline) if publication is not None else None)


def _counted(user_id: int, lab_id: str, task_id: str) -> Any:
    # A format error found by a worker spends no attempt, like one found at the POST; nor does our own failure
    # (the grader error's message tells the student so). Queued, running and graded ones are spent.
    return (Submission.user_id == user_id, Submission.lab_id == lab_id, Submission.task_id == task_id,
            Submission.error_kind.is_(None))


def attempt_number(db: Session, row: Submission) -> int | None:
    """Which of the student's spent attempts at the task ``row`` is (1, 2, …); None if it spent none.

    The row's own ``attempt`` is its place among everything filed (what keeps two concurrent POSTs from
    taking the same one); a format error filed before it is not an attempt, so it is not counted here.
    """
    if row.error_kind is not None:
        return None
    return int(db.scalar(select(func.count()).where(*_counted(row.user_id, row.lab_id, row.task_id),
                                                    Submission.attempt <= row.attempt)) or 0)


def attempts_used(db: Session, user_id: int, lab_id: str, task_id: str) -> tuple[int, datetime | None]:
    count, last = db.execute(select(func.count(), func.max(Submission.created_at))
                             .where(*_counted(user_id, lab_id, task_id))).one()
    return int(count), aware(last)


def lab_detail(db: Session, record: LabSheetRecord, user: User, key: bytes) -> LabPublic:
    sheet = sheets.sheet_of(record)
    pub = publication_for(db, record.id, user)
    drawn: dict[str, dict[str, float]] = {}
    if not user.is_instructor:
        sheets.variant_of(db, sheet, user, key)  # drawn and recorded the first time the student opens the lab
        drawn = labs.draw_specs(sheet, user.username, sheets.variant_source(db, key, sheet.id, user.course_id))
    tasks = []
    for task in sheet.tasks:
        used, last = attempts_used(db, user.id, record.id, task.id)
        next_at = last + timedelta(seconds=task.cooldown_s) if last is not None and task.cooldown_s else None
        tasks.append(TaskPublic(
            id=task.id, title=task.title, points=task.points, kind=task.kind,
            submission_schema=api_schema(sheet, task), attempts=task.attempts, attempts_used=used,
            attempts_left=None if task.attempts is None else max(0, task.attempts - used),
            cooldown_s=task.cooldown_s, next_submission_at=next_at if next_at and next_at > utcnow() else None,
            deadline=deadline_of(task, pub), feedback=task.feedback, specs=_specs(task, drawn.get(task.id)),
            bench=_bench(sheet, task, drawn.get(task.id))))
    base = summary(db, record, user)
    # The student's own values to measure: a drawn value every sample shows (the control period) is not one.
    hidden = sheets.hidden_paths(sheet)
    return LabPublic(**base.model_dump(), markdown=sheet.body, fixed=dict(sheet.fixed),
                     randomised=[r.path for r in sheet.randomise if r.path in hidden], tasks=tasks)


def _bench(sheet: labs.LabSheet, task: labs.Task, drawn: dict[str, float] | None) -> BenchRunPublic | None:
    found = labs.bench_conditions(sheet, task, drawn)
    if found is None:
        return None
    return BenchRunPublic(scenario=found.scenario, duration_s=found.duration_s, setup=dict(found.setup))


def _specs(task: labs.Task, drawn: dict[str, float] | None) -> list[SpecPublic]:
    """A student's own specs (their values); an instructor's view: the ranges they are drawn from."""
    return [SpecPublic(name=s.name, label=s.label, unit=s.unit, value=drawn[s.name] if drawn is not None else None,
                       low=None if drawn is not None or s.choices else s.low,
                       high=None if drawn is not None or s.choices else s.high,
                       choices=list(s.choices) if s.choices and drawn is None else None, setting=s.setting or None)
            for s in task.specs]


WINDOW_SCHEMA: dict[str, Any] = {
    "type": "object", "additionalProperties": False, "required": ["session_id", "from_index", "to_index"],
    "properties": {"session_id": {"type": "string", "description": "One of your lab sessions of this lab."},
                   "from_index": {"type": "integer", "minimum": 0, "description": "First sample of the window."},
                   "to_index": {"type": "integer", "minimum": 1, "description": "One past its last sample."}}}


def api_schema(sheet: labs.LabSheet, task: labs.Task) -> dict[str, Any]:
    """What the API takes for ``task``: the sheet's schema, except a recording window is named by sample index
    in one of the student's own sessions (the server reads the samples; none are uploaded)."""
    if task.kind == "recording":
        # The shortest window, as the parser refuses it: the page checks it before sending.
        return {**WINDOW_SCHEMA, "x-min-duration-s": task.min_duration_s}
    return labs.submission_schema(sheet, task.id)


def submit(db: Session, user: User, lab_id: str, task_id: str, answer: Any, idempotency_key: str | None,
           recording: labs.Recording | None = None, *, key: bytes) -> tuple[Submission, bool]:
    """File a submission (queued) or find the one an Idempotency-Key names; (row, replayed)."""
    if idempotency_key is not None:
        found = _by_key(db, user, idempotency_key, lab_id, task_id)
        if found is not None:
            return found, True
    record = visible_record(db, lab_id, user)
    sheet = sheets.sheet_of(record)
    try:
        task = sheet.task(task_id)
    except KeyError:
        raise NotFound(f"Lab {lab_id} has no task {task_id}.") from None
    pub = publication_for(db, lab_id, user)
    deadline = deadline_of(task, pub)
    now = utcnow()
    if deadline is not None and now > deadline and not user.is_instructor:
        raise Conflict(f"The deadline of {lab_id}/{task_id} was {deadline.isoformat()}; no more submissions.",
                       code="deadline")
    try:
        check_format(sheet, task, user.username, answer, recording,
                     sheets.variant_source(db, key, lab_id, user.course_id))
    except labs.SubmissionFormatError as exc:
        raise InvalidInput(str(exc), field=exc.field or None, code="submission_format") from None
    used, last = attempts_used(db, user.id, lab_id, task_id)
    if task.attempts is not None and used >= task.attempts:
        raise Conflict(f"You have used all {task.attempts} attempts at {lab_id}/{task_id}.", code="attempts")
    if last is not None and task.cooldown_s and (now - last).total_seconds() < task.cooldown_s:
        wait = task.cooldown_s - (now - last).total_seconds()
        raise TooManyRequests(f"{lab_id}/{task_id} has a {task.cooldown_s:g} s cooldown between attempts; "
                              f"try again in {wait:.0f} s.", retry_after_s=wait, code="cooldown")
    packed = _packed(recording)
    highest = db.scalar(select(func.max(Submission.attempt)).where(
        Submission.user_id == user.id, Submission.lab_id == lab_id, Submission.task_id == task_id)) or 0
    # Every read above, the writes last: SQLite's one write lock is held only from here to the commit.
    # The publication locked first: a redraw waits for this submission (then refuses), or this one for it.
    sheets.publication_of(db, lab_id, user.course_id, lock=True)
    variant = sheets.variant_of(db, sheet, user, key)
    row = Submission(id=uuid.uuid4().hex, lab_id=lab_id, task_id=task_id, user_id=user.id, course_id=user.course_id,
                     attempt=highest + 1, idempotency_key=idempotency_key, answer=answer,
                     recording=packed, status="queued", sheet_version=str(sheet.version),
                     sheet_sha256=sheet.sha256, variant=variant, created_at=now, runs=0, generation=0)
    try:
        with db.begin_nested():
            db.add(row)
    except IntegrityError:
        if idempotency_key is not None:
            found = _by_key(db, user, idempotency_key, lab_id, task_id)
            if found is not None:
                return found, True
        raise Conflict("Another submission of yours to this task was filed at the same moment; look at your "
                       "submissions before sending it again.", code="attempts") from None
    return row, False


def _packed(recording: labs.Recording | None) -> bytes | None:
    from .jobs import pack_recording

    return pack_recording(recording) if recording is not None else None


def _by_key(db: Session, user: User, key: str, lab_id: str, task_id: str) -> Submission | None:
    found = db.scalar(select(Submission).where(Submission.user_id == user.id, Submission.idempotency_key == key))
    if found is not None and (found.lab_id, found.task_id) != (lab_id, task_id):
        raise Conflict(f"Idempotency-Key {key!r} was used for a submission to {found.lab_id}/{found.task_id}.",
                       field="Idempotency-Key", code="idempotency_key")
    return found


def get_submission(db: Session, submission_id: str, user: User) -> Submission:
    """The submission if ``user`` may see it: its student, or an instructor of its course; else 404."""
    row = db.get(Submission, submission_id)
    if row is not None and (row.user_id == user.id or (user.is_instructor and user.course_id is not None
                                                        and row.course_id == user.course_id)):
        return row
    raise NotFound(f"No submission {submission_id}.")


def _task_of(db: Session, row: Submission) -> tuple[labs.LabSheet | None, labs.Task | None]:
    record = db.get(LabSheetRecord, row.lab_id)
    if record is None:
        return None, None
    sheet = sheets.sheet_of(record)
    try:
        return sheet, sheet.task(row.task_id)
    except KeyError:
        return sheet, None


def public(db: Session, row: Submission, viewer: User) -> SubmissionPublic:
    """The submission as ``viewer`` may see it now: instructors all of it, students per the sheet's rule."""
    student = db.scalar(select(User.username).where(User.id == row.user_id)) or "?"
    out: dict[str, Any] = {"id": row.id, "lab": row.lab_id, "task": row.task_id, "student": student,
                           "attempt": attempt_number(db, row), "status": row.status,
                           "created_at": aware(row.created_at), "graded_at": aware(row.graded_at)}
    # What was sent is its student's own (no variant value in it): shown whatever the feedback rule.
    sheet, task = _task_of(db, row)
    out["answer"] = sent(sheet, task, row.answer)
    if viewer.is_instructor:
        out["trail"] = trail.history(db, row.id)
    if row.status == "error":
        out["error"] = (row.result or {}).get("error")
    if row.status != "graded" or row.result is None:
        return SubmissionPublic(**out)
    doc = dict(row.result)
    override = trail.latest_override(db, row.id)
    if override is not None and doc.get("max_points"):
        doc["points"] = override.points
        doc["score"] = min(1.0, override.points / doc["max_points"])
    if not viewer.is_instructor:
        if task is not None:
            doc = labs.student_view(doc, task, deadline_of(task, publication_for(db, row.lab_id, viewer)), utcnow())
        else:  # the lab or the task is gone: nothing but the score (labs.feedback cannot judge the rest)
            doc = {k: doc.get(k) for k in ("score", "points", "max_points")}
    # An override is a score: held back with the score where the sheet holds the feedback until the deadline.
    shown_override = override if viewer.is_instructor or doc.get("score") is not None else None
    out.update(score=doc.get("score"), points=doc.get("points"), max_points=doc.get("max_points"),
               feedback_after=doc.get("feedback_after"), override=shown_override)
    if "checks" in doc:
        out["checks"] = [CheckPublic(**c) for c in doc["checks"]]
        out["plots"] = doc.get("plots")
        out["provenance"] = doc.get("provenance")
        out["output"] = doc.get("output") or None
        out["fault"] = doc.get("fault")
    return SubmissionPublic(**out)


def instructor_of(user: User, course: str) -> None:
    if not user.is_instructor or user.course_name != course:
        raise Forbidden(f"Only an instructor of {course} may do this.")


def course_row(db: Session, name: str) -> Course:
    row = db.scalar(select(Course).where(Course.name == name))
    if row is None:
        raise NotFound(f"No course {name}.")
    return row


def publish(db: Session, user: User, lab_id: str, course: str, deadline: datetime | None) -> Publication:
    instructor_of(user, course)
    record = sheets.get_record(db, lab_id)
    course_id = course_row(db, course).id
    pub = db.scalar(select(Publication).where(Publication.lab_id == record.id, Publication.course_id == course_id))
    if pub is None:
        pub = Publication(lab_id=record.id, course_id=course_id, published_at=utcnow())
        db.add(pub)
    pub.deadline = deadline
    db.flush()
    return pub


def redraw(db: Session, user: User, lab_id: str, course: str) -> int:
    """Draw the course's variants of the lab anew (a new salt); only before its first submission.

    After one, a variant is what a grade was given on (and a regrade must find it again): 409. Returns how
    many recorded variants were discarded; each is drawn again, from the new salt, on its next use.
    """
    instructor_of(user, course)
    sheets.get_record(db, lab_id)
    course_id = course_row(db, course).id
    pub = sheets.publication_of(db, lab_id, course_id, lock=True)  # no submission is filed while we look
    if pub is None:
        raise NotFound(f"{lab_id} is not published to {course}; publish it first.", field="course")
    filed = db.scalar(select(func.count()).select_from(Submission).where(Submission.lab_id == lab_id,
                                                                         Submission.course_id == course_id)) or 0
    if filed:
        raise Conflict(f"{course}'s students have filed {filed} submission(s) to {lab_id}: their variants are "
                       f"what those were graded on, so they can no longer be redrawn.", code="variants_in_use")
    pub.variant_salt = new_salt()
    students = select(User.id).where(User.course_id == course_id)
    gone = db.execute(delete(VariantRecord).where(VariantRecord.lab_id == lab_id, VariantRecord.user_id.in_(students)))
    db.flush()
    return int(gone.rowcount or 0)  # type: ignore[attr-defined]


def course_variants(db: Session, lab_id: str, course: str, key: bytes) -> tuple[dict[int, Any], frozenset[str]]:
    """Each student's variant of the lab in ``course`` as the server draws it now (user id → drawn values), and
    the paths drawn: what their open lab sessions must run."""
    sheet = sheets.sheet_of(sheets.get_record(db, lab_id))
    course_id = course_row(db, course).id
    source = sheets.variant_source(db, key, lab_id, course_id)
    students = db.execute(select(User.id, User.username).where(User.course_id == course_id, User.role == "student",
                                                              User.removed_at.is_(None)))
    return ({uid: labs.draw_variant(sheet, name, source) for uid, name in students},
            frozenset(r.path for r in sheet.randomise))


def override(db: Session, user: User, submission_id: str, points: float, reason: str) -> Submission:
    row = get_submission(db, submission_id, user)
    if not user.is_instructor:
        raise Forbidden("Only instructors may override a grade.")
    if row.status != "graded" or row.max_points is None:
        raise Conflict("Only a graded submission's grade can be overridden.", code="not_graded")
    if points > row.max_points:
        raise InvalidInput(f"points: at most {row.max_points:g}, the task's", field="points")
    trail.record_override(db, user, row, points, reason)
    return row
