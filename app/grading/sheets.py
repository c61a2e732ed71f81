"""Lab sheets as the server keeps them: the Markdown source in the database, parsed once per text.

The six built-in labs are stored like any upload (so a course's sheet is
one kind of row whoever wrote it) and put there on start. A student's
variant is drawn by :mod:`labs` from the sheet and the student's name and
recorded here on first use; a sheet whose text changes redraws it.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Any

from sqlalchemy import select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

import labs

from ..errors import NotFound
from ..models import LabSheetRecord, User, VariantRecord, utcnow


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


def variant_of(db: Session, sheet: labs.LabSheet, user: User) -> dict[str, Any]:
    """``user``'s variant of ``sheet`` (randomised paths → values), recorded on first use."""
    values = labs.draw_variant(sheet, user.username)
    # The draw is a function of the lab's seed and the student's name (labs.variants): that seed is recorded.
    seed = str(sheet.seed)
    row = db.get(VariantRecord, (sheet.id, user.id))
    if row is None:
        try:
            with db.begin_nested():
                db.add(VariantRecord(lab_id=sheet.id, user_id=user.id, values=values, seed=seed))
        except IntegrityError:  # a concurrent request recorded the same draw
            pass
    elif row.values != values or row.seed != seed:
        row.values, row.seed = values, seed  # the sheet's randomisation was changed and republished
    return values


def student_setup(sheet: labs.LabSheet, username: str) -> dict[str, Any]:
    """The student's bench: defaults, the sheet's fixes and their variant, validated (flat paths)."""
    return dict(labs.variant_setup(sheet, username))


def hidden_paths(sheet: labs.LabSheet) -> frozenset[str]:
    """The student's own parameters, not shown to them (:meth:`labs.LabSheet.hidden_paths`)."""
    return sheet.hidden_paths()


def locked_paths(sheet: labs.LabSheet) -> frozenset[str]:
    """What a student's lab session may not change (:meth:`labs.LabSheet.locked_paths`, as their submissions)."""
    return sheet.locked_paths()


def select_records(db: Session) -> list[LabSheetRecord]:
    return list(db.scalars(select(LabSheetRecord).order_by(LabSheetRecord.id)))


def lab_bench(database: Any, lab_id: str, rig: str, user: User) -> Any:
    """What a lab session of ``user`` starts from: their variant's setup, and the paths they may not change."""
    from ..errors import InvalidInput
    from ..live.manager import LabBench
    from .service import visible_record

    with database.session() as db:
        sheet = sheet_of(visible_record(db, lab_id, user))
        if sheet.rig != rig:
            raise InvalidInput(f"rig: lab {lab_id} runs on the {sheet.rig} rig, not {rig}", field="rig")
        variant_of(db, sheet, user)
    return LabBench(lab_id=sheet.id, base=labs.variant_setup(sheet, user.username), locked=locked_paths(sheet),
                    hidden=hidden_paths(sheet))


def lab_locks(database: Any, lab_id: str) -> tuple[frozenset[str], frozenset[str]]:
    """The locked and the hidden paths of lab ``lab_id``'s sessions (none if the lab is gone)."""
    with database.session() as db:
        record = db.get(LabSheetRecord, lab_id)
        if record is None:
            return frozenset(), frozenset()
        sheet = sheet_of(record)
        return locked_paths(sheet), hidden_paths(sheet)
