"""An instructor's tools for a sheet before it is published: validate a text, read a sheet's text, preview it,
audit it.

The instructor's page needs these beside the upload (POST/PUT /labs): a
check that stores nothing, the source to edit (a built-in's included), and
the sheet as a chosen student would see it, with that student's variant.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Query
from pydantic import BaseModel, Field
from sqlalchemy import select

import labs

from ..deps import DbSession, Instructor, VariantKey
from ..errors import InvalidInput, NotFound
from ..grading import audits, service, sheets
from ..grading.schemas import LabPublic, LabUpload
from ..models import User

router = APIRouter(prefix="/labs", tags=["labs"])


class SheetChecked(BaseModel):
    id: str
    title: str
    version: str
    rig: str
    tasks: list[str] = Field(description="The tasks' ids, in the sheet's order.")


class SheetSource(BaseModel):
    id: str
    builtin: bool
    source: str = Field(description="The sheet's whole text: YAML front matter and Markdown.")


class LabPreview(LabPublic):
    student: str | None = Field(description="Whose variant this is (null: none chosen).")
    variant: dict[str, Any] = Field(description="That student's drawn values of the randomised settings (flat paths): "
                                    "the server's keyed draw for your course's publication.")
    noise_seed: int | None = Field(description="The base of that student's graded runs' noise. Saved with the "
                                   "variant, this JSON grades their work offline as the server does: "
                                   "`dynolab lab grade sheet.md answer.json --variant this.json`.")
    specs: dict[str, dict[str, float]] = Field(default_factory=dict, description="That student's specs, task by "
                                               "task (what their tasks ask them to meet).")


class FigurePublic(BaseModel):
    rate: float | None = Field(description="The share, 0–1; null: not computed (the note says why).")
    n: int = Field(description="Trials it was measured on.")
    note: str = Field(description="How it was measured, or why it was not.")
    simulated: float | None = Field(None, description="Guessing: the share of simulated guessers who passed.")
    simulated_n: int = 0


class TaskAuditPublic(BaseModel):
    task: str
    kind: str
    feedback: str
    attempts: int | None
    guess: FigurePublic = Field(description="A blind guesser's chance of full marks within the attempts.")
    copy_: FigurePublic = Field(alias="copy", description="The chance a classmate's correct answer passes.")
    reference: FigurePublic = Field(description="Share of variants on which the reference gets full marks.")
    honest: FigurePublic = Field(description="Share on which a simulated honest student gets full marks.")
    thresholds: dict[str, float]
    warnings: list[str] = Field(description="What is past the thresholds, one sentence each.")


class LabAudit(BaseModel):
    lab: str
    sheet_sha256: str
    variants: int
    run_variants: int
    tasks: list[TaskAuditPublic]


def _issues(exc: labs.SheetError) -> InvalidInput:
    lines = "; ".join(f"line {i.line}: {i.field}: {i.message}" for i in exc.issues)
    first = exc.issues[0] if exc.issues else None
    return InvalidInput(f"The lab sheet has {len(exc.issues)} problem(s): {lines}",
                        field=first.field if first else "source", code="sheet")


@router.post("/validate", response_model=SheetChecked)
def validate_sheet(body: LabUpload, user: Instructor) -> SheetChecked:
    """Check a sheet's text without storing it: 422 with every problem at its line, else what it holds."""
    try:
        sheet = labs.parse_sheet(body.source, "upload.md")
    except labs.SheetError as exc:
        raise _issues(exc) from None
    return SheetChecked(id=sheet.id, title=sheet.title, version=str(sheet.version), rig=sheet.rig,
                        tasks=[t.id for t in sheet.tasks])


@router.get("/{lab_id}/source", response_model=SheetSource)
def read_source(lab_id: str, user: Instructor, db: DbSession) -> SheetSource:
    """A stored sheet's whole text, to edit (instructors)."""
    record = sheets.get_record(db, lab_id)
    return SheetSource(id=record.id, builtin=record.builtin, source=record.source)


@router.get("/{lab_id}/preview", response_model=LabPreview)
def preview_lab(lab_id: str, user: Instructor, db: DbSession, key: VariantKey,
                student: str | None = Query(None, max_length=64, description="A student of your course."),
                ) -> LabPreview:
    """The lab as a student of your course sees it, with that student's variant (drawn, not recorded): an export."""
    record = sheets.get_record(db, lab_id)
    detail = service.lab_detail(db, record, user, key)
    variant: dict[str, Any] = {}
    specs: dict[str, dict[str, float]] = {}
    noise_seed = None
    if student:
        found = db.scalar(select(User).where(User.username == student, User.course_id == user.course_id))
        if found is None:
            raise NotFound(f"No student {student} in your course.", field="student")
        source = sheets.variant_source(db, key, lab_id, user.course_id)
        sheet = sheets.sheet_of(record)
        variant = dict(labs.draw_variant(sheet, student, source))
        specs = labs.draw_specs(sheet, student, source)
        noise_seed = source.seed(sheet, student, "")
    return LabPreview(**detail.model_dump(), student=student, variant=variant, noise_seed=noise_seed, specs=specs)


@router.get("/{lab_id}/audit", response_model=LabAudit, response_model_by_alias=True)
def audit_lab(lab_id: str, user: Instructor, db: DbSession,
              variants: int = Query(20, ge=2, le=50, description="Made-up students whose variants are drawn."),
              run_variants: int = Query(0, ge=0, le=3, description="Of them, for the tasks that run the rig "
                                                                     "(0: not audited here; seconds each)."),
              ) -> LabAudit:
    """Guessing, copying, reference and honest shares per task of a lab (instructors; kept by sheet hash)."""
    sheet = sheets.sheet_of(sheets.get_record(db, lab_id))
    return LabAudit.model_validate(audits.audit_of(sheet, variants, run_variants).to_json())
