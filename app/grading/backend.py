"""The grading backend the server runs: its own worker processes, or Procrastinate jobs for `dynolab worker`.

Both end in :func:`.jobs.grade_submission` on the same rows; the switch is
``Settings.grading_queue``. Nothing else in the server asks which it has.
"""

from __future__ import annotations

import asyncio
import logging
from typing import Any

from ..db import Database
from ..settings import Settings
from .embedded import WorkerPool
from .jobs import due, own_ahead

log = logging.getLogger(__name__)

#: Submissions filed at once. A surge is CPU and SQLite's one write lock: 40 request threads taking turns at
#: the GIL hold that lock while descheduled, and the workers' claims queue behind them.
FILING_AT_ONCE = 2
#: A queued row older than this with no job (the server died between the commit and the defer) is deferred again.
SWEEP_S = 5.0


class Grading:
    def __init__(self, settings: Settings, db: Database):
        self.settings, self.db = settings, db
        self.pool: WorkerPool | None = None
        self.queue: Any = None  # procrastinate.App
        self._sweeper: asyncio.Task | None = None
        self.filing = asyncio.Semaphore(FILING_AT_ONCE)

    async def start(self) -> None:
        s = self.settings
        if s.grading_queue == "procrastinate":
            from . import pq

            self.queue = pq.make_app(s.db_url, s.grading_lease_s, s.variants_key)
            await self.queue.open_async()
            await pq.ensure_schema(self.queue)
            self._sweeper = asyncio.create_task(self._sweep())
        else:
            self.pool = WorkerPool(s.db_url, s.grading_workers, s.grading_lease_s, s.grading_poll_s, s.variants_key)
            await self.pool.start()

    async def enqueue(self, submission_ids: list[str]) -> None:
        """Tell the queue; the embedded workers need no telling (they poll the rows)."""
        if self.queue is None:
            return
        from . import pq

        try:
            ahead = await asyncio.to_thread(own_ahead, self.db, submission_ids)
        except Exception:  # the rows are queued all the same: the sweeper defers them again
            log.exception("could not place the grading jobs of %s", submission_ids)
            return
        for sid in submission_ids:
            try:
                await pq.defer(self.queue, sid, ahead.get(sid, 0))
            except Exception:  # the row is queued all the same: the sweeper defers it again
                log.exception("could not defer the grading job of %s", sid)

    async def _sweep(self) -> None:
        from . import pq

        while True:
            await asyncio.sleep(SWEEP_S)
            try:
                ids = await asyncio.to_thread(due, self.db, 500)
                ahead = await asyncio.to_thread(own_ahead, self.db, ids)
                for sid in ids:
                    await pq.defer(self.queue, sid, ahead.get(sid, 0))
            except Exception:
                log.exception("grading sweeper")

    async def stop(self) -> None:
        if self._sweeper is not None:
            self._sweeper.cancel()
            try:
                await self._sweeper
            except asyncio.CancelledError:
                pass
        if self.queue is not None:
            await self.queue.close_async()
        if self.pool is not None:
            await self.pool.stop()
