"""A lab's live sessions: the bench a student's session of a lab starts from, and what it may not change."""

from __future__ import annotations

import labs

from ..db import Database
from ..errors import InvalidInput
from ..live.session import LabBench
from ..models import LabSheetRecord, User
from .service import visible_record
from .sheets import hidden_paths, locked_paths, sheet_of, variant_of, variant_source


def lab_bench(database: Database, lab_id: str, rig: str, user: User, key: bytes) -> LabBench:
    """What a lab session of ``user`` starts from: their variant's setup, and the paths they may not change."""
    with database.session() as db:
        sheet = sheet_of(visible_record(db, lab_id, user))
        if sheet.rig != rig:
            raise InvalidInput(f"rig: lab {lab_id} runs on the {sheet.rig} rig, not {rig}", field="rig")
        variant_of(db, sheet, user, key)
        base = labs.variant_setup(sheet, user.username, variant_source(db, key, sheet.id, user.course_id))
    return LabBench(lab_id=sheet.id, base=base, locked=locked_paths(sheet), hidden=hidden_paths(sheet))


def lab_locks(database: Database, lab_id: str) -> tuple[frozenset[str], frozenset[str]]:
    """The locked and the hidden paths of lab ``lab_id``'s sessions (none if the lab is gone)."""
    with database.session() as db:
        record = db.get(LabSheetRecord, lab_id)
        if record is None:
            return frozenset(), frozenset()
        sheet = sheet_of(record)
        return locked_paths(sheet), hidden_paths(sheet)
