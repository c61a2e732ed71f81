"""Lab sheets as the server keeps them: the Markdown source in the database, parsed once per text.

The six built-in labs are stored like any upload (so a course's sheet is
one kind of row whoever wrote it) and put there on start. A student's
variant is drawn by :mod:`labs` from the server's keyed source
(:func:`variant_source`: the server's secret variant key, the course, the
lab and the publication's salt) and recorded here on first use; a sheet
whose randomisation changes, or a publication redrawn, redraws it. Every
server path that needs a variant — the lab page, a lab session's bench, the
POST's format check, the worker's grade, the preview — comes through here.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Any

from sqlalchemy import select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

import labs
from labs.feedback import session_locked_paths

from ..errors import NotFound
from ..models import LabSheetRecord, Publication, User, VariantRecord, utcnow

#: The publication part of the draw for a lab not published to the user's course (an instructor trying it).
UNPUBLISHED = "unpublished"


@lru_cache(maxsize=256)
def parse(source: str, lab_id: str) -> labs.LabSheet:
    """The sheet in ``source`` (a :class:`labs.SheetError` if it is not one); one parse per text."""
    return labs.parse_sheet(source, f"{lab_id}.md")


def sheet_of(record: LabSheetRecord) -> labs.LabSheet:
    return parse(record.source, record.id)


def get_record(db: Session, lab_id: str) -> LabSheetRecord:
    record = db.get(LabSheetRecord, lab_id)
    if record is None:
        raise NotFound(f"No lab {lab_id}.")
    return record


def store(db: Session, sheet: labs.LabSheet, source: str, *, owner_id: int | None, builtin: bool = False,
          record: LabSheetRecord | None = None) -> LabSheetRecord:
    """Insert (or, given ``record``, replace) a sheet's row from its parsed form and its text."""
    now = utcnow()
    if record is None:
        record = LabSheetRecord(id=sheet.id, created_at=now, owner_id=owner_id, builtin=builtin)
        db.add(record)
    record.version, record.title, record.rig = sheet.version, sheet.title, sheet.rig
    record.source, record.sha256, record.updated_at = source, sheet.sha256, now
    db.flush()
    return record


def ensure_builtins(db: Session) -> list[str]:
    """Store every built-in lab not stored yet (a stored one is the course's, perhaps edited: kept)."""
    added = []
    for sheet in labs.builtin_sheets():
        if db.get(LabSheetRecord, sheet.id) is not None:
            continue
        source = Path(sheet.file).read_text(encoding="utf-8")
        try:
            with db.begin_nested():
                store(db, parse(source, sheet.id), source, owner_id=None, builtin=True)
        except IntegrityError:  # another server process stored it first
            continue
        added.append(sheet.id)
    return added


def publication_of(db: Session, lab_id: str, course_id: int | None, *, lock: bool = False) -> Publication | None:
    """The lab's publication to the course; ``lock``: its row locked to the transaction's end and read afresh,
    so a redraw and a submission of the same publication take turns (PostgreSQL; SQLite has one writer)."""
    if course_id is None:
        return None
    query = select(Publication).where(Publication.lab_id == lab_id, Publication.course_id == course_id)
    if lock:
        query = query.with_for_update().execution_options(populate_existing=True)
    return db.scalar(query)


def variant_source(db: Session, key: bytes, lab_id: str, course_id: int | None) -> labs.KeyedSource:
    """The server's draw for lab ``lab_id`` in course ``course_id``: keyed, per publication and its salt."""
    pub = publication_of(db, lab_id, course_id)
    publication = f"{pub.id}.{pub.variant_salt}" if pub is not None else UNPUBLISHED
    return labs.KeyedSource(key, "" if course_id is None else str(course_id), lab_id, publication)


def variant_of(db: Session, sheet: labs.LabSheet, user: User, key: bytes) -> dict[str, Any]:
    """``user``'s variant of ``sheet`` (randomised paths → values), recorded on first use."""
    source = variant_source(db, key, sheet.id, user.course_id)
    values = labs.draw_variant(sheet, user.username, source)
    pub = publication_of(db, sheet.id, user.course_id)
    # What the draw was made under: the publication's salt (never the key, never a seed of the draw).
    drawn_under = pub.variant_salt if pub is not None else UNPUBLISHED
    row = db.get(VariantRecord, (sheet.id, user.id))
    if row is None:
        try:
            with db.begin_nested():
                db.add(VariantRecord(lab_id=sheet.id, user_id=user.id, values=values, seed=drawn_under,
                                     publication_id=pub.id if pub is not None else None))
        except IntegrityError:  # a concurrent request recorded the same draw
            pass
    elif row.values != values or row.seed != drawn_under:
        # The sheet's randomisation was changed and republished, or the publication redrawn.
        row.values, row.seed, row.publication_id = values, drawn_under, pub.id if pub is not None else None
    return values


def hidden_paths(sheet: labs.LabSheet) -> frozenset[str]:
    """What a student's lab session does not show them: decided by :func:`labs.hidden_paths`."""
    return labs.hidden_paths(sheet)


def locked_paths(sheet: labs.LabSheet) -> frozenset[str]:
    """What a student's lab session may not change: decided by :func:`labs.feedback.session_locked_paths`."""
    return session_locked_paths(sheet)


def select_records(db: Session) -> list[LabSheetRecord]:
    return list(db.scalars(select(LabSheetRecord).order_by(LabSheetRecord.id)))
