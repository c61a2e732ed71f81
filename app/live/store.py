"""Where live sessions persist between server runs: one row each in the database."""

from __future__ import annotations

from typing import Any

from sqlalchemy import delete, select

from ..db import Database
from ..models import Course, HardwareRig, SessionRecord, User


class SessionStore:
    """Synchronous; the manager calls it on its own database thread, in order."""

    def __init__(self, db: Database):
        self.db = db

    def load_all(self) -> list[tuple[SessionRecord, str, str | None, HardwareRig | None]]:
        with self.db.session() as db:
            query = (select(SessionRecord, User.username, Course.name, HardwareRig)
                     .join(User, User.id == SessionRecord.owner_id)
                     .outerjoin(Course, Course.id == SessionRecord.course_id)
                     .outerjoin(HardwareRig, HardwareRig.id == SessionRecord.hardware_id)
                     .order_by(SessionRecord.created_at))
            return [(rec, username, course, rig) for rec, username, course, rig in db.execute(query).all()]

    def save(self, snapshot: dict[str, Any]) -> None:
        with self.db.session() as db:
            db.merge(SessionRecord(**snapshot))

    def save_many(self, snapshots: list[dict[str, Any]]) -> None:
        with self.db.session() as db:
            for snapshot in snapshots:
                db.merge(SessionRecord(**snapshot))

    def delete(self, session_id: str) -> None:
        with self.db.session() as db:
            db.execute(delete(SessionRecord).where(SessionRecord.id == session_id))
