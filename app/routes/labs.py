"""Lab sheets: list, read (with your attempts and your variant's fixed part), upload, replace, publish, regrade."""

from __future__ import annotations

import asyncio
from typing import Any

from fastapi import APIRouter, Request

import labs

from ..deps import CurrentUser, DbSession, Instructor, VariantKey
from ..errors import Conflict, Forbidden, InvalidInput
from ..grading import regrades, service, sheets
from ..grading.schemas import (
    LabPublic,
    LabsPublic,
    LabUpload,
    PublicationPublic,
    PublishRequest,
    RedrawPublic,
    RedrawRequest,
    RegradePublic,
    RegradeRequest,
)
from ..models import LabSheetRecord

router = APIRouter(prefix="/labs", tags=["labs"])


def _parsed(source: str, lab_id: str = "upload") -> labs.LabSheet:
    """The uploaded sheet, or a 422 listing every issue with its line (``field``: the first's)."""
    try:
        return sheets.parse(source, lab_id)
    except labs.SheetError as exc:
        first = exc.issues[0] if exc.issues else None
        lines = "; ".join(f"line {i.line}: {i.field}: {i.message}" for i in exc.issues)
        raise InvalidInput(f"The lab sheet has {len(exc.issues)} problem(s): {lines}",
                           field=first.field if first else "source", code="sheet") from None


@router.get("", response_model=LabsPublic)
def list_labs(user: CurrentUser, db: DbSession) -> LabsPublic:
    """Labs you can work (students: those published to your course; instructors: all)."""
    data = service.list_labs(db, user)
    return LabsPublic(data=data, count=len(data))


@router.get("/{lab_id}", response_model=LabPublic)
def read_lab(lab_id: str, user: CurrentUser, db: DbSession, key: VariantKey) -> LabPublic:
    """The sheet (Markdown), what it fixes, each task's submission JSON Schema, attempts left, cooldown, deadline."""
    return service.lab_detail(db, service.visible_record(db, lab_id, user), user, key)


@router.post("", response_model=LabPublic, status_code=201)
def upload_lab(body: LabUpload, user: Instructor, db: DbSession, key: VariantKey) -> LabPublic:
    """Upload a new lab sheet (instructors); every problem is reported with its line."""
    sheet = _parsed(body.source)
    if db.get(LabSheetRecord, sheet.id) is not None:
        raise Conflict(f"There is already a lab {sheet.id}; PUT /labs/{sheet.id} replaces it.", field="id")
    record = sheets.store(db, sheet, body.source, owner_id=user.id)
    return service.lab_detail(db, record, user, key)


@router.put("/{lab_id}", response_model=LabPublic)
def replace_lab(lab_id: str, body: LabUpload, user: Instructor, db: DbSession, key: VariantKey) -> LabPublic:
    """Replace a sheet you uploaded (its id must stay); then regrade to apply it to earlier submissions."""
    record = sheets.get_record(db, lab_id)
    if record.builtin or record.owner_id != user.id:
        raise Forbidden(f"{lab_id} is {'built in' if record.builtin else 'another instructor’s'}; upload a copy "
                        f"under a new id instead.")
    sheet = _parsed(body.source, lab_id)
    if sheet.id != lab_id:
        raise InvalidInput(f"id: the sheet says {sheet.id!r}, the URL {lab_id!r}", field="id")
    sheets.store(db, sheet, body.source, owner_id=user.id, record=record)
    return service.lab_detail(db, record, user, key)


@router.post("/{lab_id}/publish", response_model=PublicationPublic)
def publish_lab(lab_id: str, body: PublishRequest, user: Instructor, db: DbSession) -> PublicationPublic:
    """Publish the lab to your course with a deadline (again: change the deadline)."""
    pub = service.publish(db, user, lab_id, body.course, body.deadline)
    return PublicationPublic(course=body.course, deadline=service.aware(pub.deadline),
                             published_at=service.aware(pub.published_at))


@router.post("/{lab_id}/variants/redraw", response_model=RedrawPublic,
             responses={409: {"description": "A student of the course has submitted: the variants are in use."}})
async def redraw_variants(lab_id: str, body: RedrawRequest, user: Instructor, request: Request) -> RedrawPublic:
    """Draw your course's variants of the lab anew, before its first submission (409 after it). Your students'
    open sessions of the lab are reset onto their new variants (a running rig is stopped first)."""

    def draw() -> tuple[int, dict[int, Any], frozenset[str]]:
        with request.app.state.db.session() as db:
            discarded = service.redraw(db, user, lab_id, body.course)
            db.commit()
            return (discarded, *service.course_variants(db, lab_id, body.course,
                                                        request.app.state.settings.variants_key))

    discarded, variants, paths = await asyncio.to_thread(draw)
    rebased = await request.app.state.live.rebase_lab(lab_id, variants, paths)
    return RedrawPublic(course=body.course, lab=lab_id, discarded=discarded, sessions_reset=rebased)


@router.post("/{lab_id}/regrade", response_model=RegradePublic, status_code=202)
async def regrade_lab(lab_id: str, user: Instructor, request: Request,
                      body: RegradeRequest | None = None) -> RegradePublic:
    """Grade your course's submissions of the lab again (after fixing its sheet); the new grades replace the old,
    which the grade trail keeps."""

    def run() -> list[str]:
        with request.app.state.db.session() as db:
            return regrades.of_lab(db, user, lab_id, request.app.state.settings.variants_key,
                                   body.reason if body else "")

    ids = await asyncio.to_thread(run)
    await request.app.state.grading.enqueue(ids)
    return RegradePublic(queued=len(ids))
