"""Where live sessions persist between server runs: one row each in the database.

Every call runs on one database thread of the store's own, so the writes keep
the order they were made in and the event loop never waits on the database.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

from sqlalchemy import delete, select

from ..db import Database
from ..models import Course, HardwareRig, SessionRecord, User
from .session import LiveSession

#: A stored session: its row, its owner's name, its course's name and its hardware rig (if any).
Stored = tuple[SessionRecord, str, str | None, HardwareRig | None]


class SessionStore:
    def __init__(self, db: Database):
        self.db = db
        self._thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="dynolab-db")
        self._pending: set[asyncio.Future] = set()

    async def _run(self, fn: Callable[..., Any], *args: Any) -> Any:
        return await asyncio.get_running_loop().run_in_executor(self._thread, fn, *args)

    async def load_all(self) -> list[Stored]:
        return await self._run(self._load_all)

    async def save(self, session: LiveSession) -> None:
        await self._run(self._save_unless_deleted, session, session.snapshot())

    def save_later(self, session: LiveSession) -> None:
        """Save from code that cannot wait (a tick's stop); :meth:`close` waits for it."""
        future = asyncio.ensure_future(self.save(session))
        self._pending.add(future)
        future.add_done_callback(self._pending.discard)

    async def save_all(self, sessions: Iterable[LiveSession]) -> None:
        await self._run(self._save_many, [s.snapshot() for s in sessions])

    async def delete(self, session_id: str) -> None:
        await self._run(self._delete, session_id)

    async def flush(self) -> None:
        """Wait for the saves made later."""
        if self._pending:
            await asyncio.gather(*self._pending, return_exceptions=True)

    def close(self) -> None:
        self._thread.shutdown(wait=True)

    # On the database thread.

    def _load_all(self) -> list[Stored]:
        with self.db.session() as db:
            query = (select(SessionRecord, User.username, Course.name, HardwareRig)
                     .join(User, User.id == SessionRecord.owner_id)
                     .outerjoin(Course, Course.id == SessionRecord.course_id)
                     .outerjoin(HardwareRig, HardwareRig.id == SessionRecord.hardware_id)
                     .order_by(SessionRecord.created_at))
            return [(rec, username, course, rig) for rec, username, course, rig in db.execute(query).all()]

    def _save_unless_deleted(self, session: LiveSession, snapshot: dict[str, Any]) -> None:
        # Checked on the database thread, in order with the delete: a save queued
        # before it runs before it; one that runs after it must not bring the row back.
        if not session.deleted:
            with self.db.session() as db:
                db.merge(SessionRecord(**snapshot))

    def _save_many(self, snapshots: list[dict[str, Any]]) -> None:
        with self.db.session() as db:
            for snapshot in snapshots:
                db.merge(SessionRecord(**snapshot))

    def _delete(self, session_id: str) -> None:
        with self.db.session() as db:
            db.execute(delete(SessionRecord).where(SessionRecord.id == session_id))
