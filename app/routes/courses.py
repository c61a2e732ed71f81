"""A course's gradebook (JSON or CSV), its students' variants of a lab, one student's submissions, and a task's
regrade."""

from __future__ import annotations

import asyncio
from typing import Literal

from fastapi import APIRouter, Query, Request
from fastapi.responses import Response
from sqlalchemy import select

import labs

from ..deps import CurrentUser, DbSession, Instructor, VariantKey
from ..errors import NotFound
from ..grading import gradebook as book
from ..grading import regrades, service, sheets
from ..grading.schemas import (
    GradebookPublic,
    RegradePublic,
    RegradeRequest,
    SubmissionsPublic,
    VariantExport,
    VariantsPublic,
)
from ..models import Submission, User

router = APIRouter(prefix="/courses", tags=["courses"])


@router.get("/{course}/gradebook", response_model=GradebookPublic,
            responses={200: {"content": {"text/csv": {}}, "description": "JSON, or CSV with ?format=csv."}})
def read_gradebook(course: str, user: CurrentUser, db: DbSession,
                   format: Literal["json", "csv"] = Query("json")) -> GradebookPublic | Response:
    """Best points of every student on every task of the labs published to the course (instructors)."""
    service.instructor_of(user, course)
    result = book.gradebook(db, service.course_row(db, course).id, course)
    if format == "csv":
        return Response(book.as_csv(result), media_type="text/csv",
                        headers={"Content-Disposition": f'attachment; filename="gradebook-{course}.csv"'})
    return result


@router.get("/{course}/students/{username}/submissions", response_model=SubmissionsPublic)
def student_submissions(course: str, username: str, user: CurrentUser, db: DbSession) -> SubmissionsPublic:
    """A student's submissions, newest first: the student's own, or any of the course's for its instructor."""
    if not (user.username == username and user.course_name == course):
        service.instructor_of(user, course)
    student = db.scalar(select(User).where(User.username == username))
    if student is None or student.course_name != course:
        raise NotFound(f"No student {username} in {course}.")
    rows = db.scalars(select(Submission).where(Submission.user_id == student.id)
                      .order_by(Submission.created_at.desc()))
    data = [service.public(db, r, user) for r in rows]
    return SubmissionsPublic(data=data, count=len(data))


@router.get("/{course}/labs/{lab_id}/variants", response_model=VariantsPublic)
def export_variants(course: str, lab_id: str, user: CurrentUser, db: DbSession, key: VariantKey) -> VariantsPublic:
    """Every student's variant of the lab, as the server draws it (instructors of the course): the exports
    `dynolab lab grade --variant` grades on."""
    service.instructor_of(user, course)
    sheet = sheets.sheet_of(sheets.get_record(db, lab_id))
    course_id = service.course_row(db, course).id
    if sheets.publication_of(db, lab_id, course_id) is None:
        raise NotFound(f"{lab_id} is not published to {course}.")
    source = sheets.variant_source(db, key, lab_id, course_id)
    students = db.scalars(select(User.username).where(User.course_id == course_id, User.role == "student",
                                                         User.removed_at.is_(None))
                          .order_by(User.username))
    data = [VariantExport(student=name, variant=labs.draw_variant(sheet, name, source),
                          noise_seed=source.seed(sheet, name, ""), specs=labs.draw_specs(sheet, name, source))
            for name in students]
    return VariantsPublic(course=course, lab=lab_id, data=data)


@router.post("/{course}/labs/{lab_id}/tasks/{task_id}/regrade", response_model=RegradePublic, status_code=202)
async def regrade_task(course: str, lab_id: str, task_id: str, user: Instructor, request: Request,
                       body: RegradeRequest | None = None) -> RegradePublic:
    """Grade every submission of the course to one task again (after fixing its sheet); the old grades stay in
    each one's grade trail."""

    def run() -> list[str]:
        with request.app.state.db.session() as db:
            service.instructor_of(user, course)
            return regrades.of_task(db, user, service.course_row(db, course).id, lab_id, task_id,
                                    request.app.state.settings.variants_key, body.reason if body else "")

    ids = await asyncio.to_thread(run)
    await request.app.state.grading.enqueue(ids)
    return RegradePublic(queued=len(ids))
