"""The simulator backend (a session's row of a batched group) and the closes that wait off the loop.

The :class:`~app.live.session.Backend` interface is declared beside the session;
the board backend is :class:`app.live.boards.Boards`, the student-code one
:class:`app.live.code.Controllers` (this one's subclass).
"""

from __future__ import annotations

import asyncio
import functools
from collections.abc import Callable
from typing import Any

import numpy as np

from sim.batch import RigBatch

from ..models import User
from .scheduler import Scheduler
from .session import LiveSession, Opening


class Closer:
    """Blocking closes (a board's port, a sandbox) on a thread each; the server's shutdown waits for them."""

    def __init__(self) -> None:
        self._pending: set[asyncio.Future] = set()

    def later(self, fn: Callable[..., Any], *args: Any, **kwargs: Any) -> None:
        future = asyncio.ensure_future(asyncio.to_thread(functools.partial(fn, *args, **kwargs)))
        self._pending.add(future)
        future.add_done_callback(self._pending.discard)

    async def wait(self) -> None:
        if self._pending:
            await asyncio.gather(*self._pending, return_exceptions=True)


class Simulated:
    """The simulator: a stopped session's rig waits parked at rest, a running one is a row of its group."""

    group_tag: str | None = None
    measured = False

    def __init__(self, scheduler: Scheduler):
        self.scheduler = scheduler

    def build(self, session: LiveSession) -> RigBatch:
        """A fresh rig at rest on the session's setup and seed (blocking: call it on a thread)."""
        return session.kind.batch([session.config], np.random.default_rng(session.seed))

    async def ready(self, session: LiveSession) -> None:
        # A session restored from the database gets its rig (at rest) when first needed.
        if session.config is None:
            session.config = await asyncio.to_thread(session.kind.config, session.setup)
        if not self.scheduler.has(session):
            batch = await asyncio.to_thread(self.build, session)
            async with self.scheduler.lock:
                if not self.scheduler.has(session):
                    self.scheduler.park(session, batch)

    async def open(self, session: LiveSession, user: User) -> Opening:
        # A rig restored after a server restart has no state yet: it starts from rest, t at 0 again.
        restored = not self.scheduler.has(session) and session.samples > 0
        await self.ready(session)
        return Opening(from_rest=restored)

    def join(self, session: LiveSession, opening: Opening) -> dict[str, Any] | None:
        from_rest = opening.from_rest or session.status == "faulted"
        if session.status == "faulted":
            self.scheduler.reset(session)
        self.scheduler.join(session)
        # from_rest: t restarts at 0 here, which the CSV shows as a new segment.
        return {"from_rest": True} if from_rest else {}

    def park(self, session: LiveSession, *, estop: bool = False) -> None:
        self.scheduler.leave(session)

    def close(self, session: LiveSession) -> None:
        self.scheduler.drop(session)

    def fault(self, session: LiveSession, rows: np.ndarray) -> str:
        t = float(rows[-1, 0]) if len(rows) else float("nan")
        return (f"Stopped at t = {t:.3f} s: the rig's state diverged (speed beyond 10⁶ rad/s or not a number). "
                f"The recording up to then is kept; change the gains or the load, then reset or run again.")
