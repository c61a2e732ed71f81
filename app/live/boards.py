"""The part of the live manager that drives hardware rigs (mixed into :class:`LiveManager`).

A hardware session holds its board only while it runs: its run needs the
booking of the slot on now and a rig no other session holds; it connects
(``hardware.connect``), joins the scheduler as a group of its own, and on
any stop — the student's, a fault, the booking's end, a pre-emption, an
e-stop, the student's page gone, the server's shutdown — its board is taken
out, its link's figures logged with the run, and closed (the board's safe
state: motor off, brake released).
"""

from __future__ import annotations

import asyncio
import dataclasses
from collections.abc import Callable
from datetime import UTC, datetime
from typing import Any

from sim.rigs import RigKind

from ..errors import Conflict
from ..models import User
from ..settings import Settings
from .hardware import HardwareBinding, close_board, link_of, link_summary, open_board
from .scheduler import Scheduler
from .session import LiveSession, Status


def _now() -> datetime:
    return datetime.now(UTC)


class BoardSessions:
    """Hardware sessions' life cycle; the manager provides what is declared here."""

    settings: Settings
    scheduler: Scheduler
    sessions: dict[str, LiveSession]
    hardware_bind: Callable[[int, User], HardwareBinding]
    kinds: dict[str, RigKind]
    #: Each hardware rig's board link as its last session left it (state, fault, jitter), by rig id.
    rig_links: dict[int, dict[str, Any]]
    #: Rigs whose board a session is opening now (by rig id: the session's id), and what stopped them meanwhile.
    _opening: dict[int, str]
    _cancel_open: dict[int, tuple[str, bool]]
    _closing: set[asyncio.Future]

    # The manager's own, which these use (defined there; LiveManager's come first in its MRO).
    def _check_can_run(self, user: User) -> None:
        raise NotImplementedError

    def _halt(self, session: LiveSession, status: Status, message: str, event: str, *,
              estop: bool = False) -> None:
        raise NotImplementedError

    def _persist_later(self, session: LiveSession) -> None:
        raise NotImplementedError

    def _event(self, session: LiveSession, event: str, **extra: Any) -> dict[str, Any]:
        raise NotImplementedError

    async def _run_board(self, session: LiveSession, user: User) -> None:
        """Run on the board: the caller's booking must be on now, and no other session may hold the rig."""
        if session.status == "running" or session.deleted:
            return
        assert session.hardware is not None
        if session.hardware.removed:
            raise Conflict(f"The rig {session.hardware.rig_name} was removed by your instructor; this session keeps "
                           f"its recording but cannot run again.", field="action")
        binding = await asyncio.to_thread(self.hardware_bind, session.hardware.rig_id, user)
        holder = self._holder(binding.rig_id)
        if holder is not None and holder is not session:
            which = f"your session {holder.name or holder.id}" if holder.owner_id == user.id else "another session"
            raise Conflict(f"The rig {binding.rig_name} is already driven by {which}; stop that one first.",
                           field="action")
        self._check_can_run(user)
        rig_id = binding.rig_id
        # Opening a board takes a second or two: the rig is reserved from here (no await since the check),
        # so a second session cannot open the same port meanwhile, and a pre-emption or an e-stop that
        # comes meanwhile is kept for when the board answers.
        if rig_id in self._opening:
            raise Conflict(f"The rig {binding.rig_name} is being started by another session; try again in a "
                           f"moment.", field="action")
        self._opening[rig_id] = session.id
        try:
            if session.config is None:
                session.config = await asyncio.to_thread(session.kind.config, session.setup)
            session.hardware = binding
            board = await asyncio.to_thread(open_board, binding, session.config, self.settings.rig_link_timeout_s)
        except BaseException:
            self._cancel_open.pop(rig_id, None)  # nothing was started: nothing is left to stop
            raise
        finally:
            del self._opening[rig_id]
        cancelled = self._cancel_open.pop(rig_id, None)
        async with self.scheduler.lock:
            if cancelled is not None:
                self._close_later(board, estop=cancelled[1])
                session.message = cancelled[0]
                session.log("stop", message=cancelled[0])
                session.changed()
                return
            if session.status == "running" or session.deleted or self._holder(rig_id) not in (None, session):
                self._close_later(board)
                return
            self._check_can_run(user)
            self.scheduler.park(session, board)
            self.scheduler.join(session)
            session.status, session.message = "running", ""
            session.link = link_of(board)
            # A board connected afresh starts its clock at 0: a new segment of the recording.
            session.log("run", from_rest=True, hardware=binding.rig_name)

    def _holder(self, rig_id: int) -> LiveSession | None:
        """The session connected to the board of rig ``rig_id``, if any."""
        return next((s for s in self.sessions.values() if s.hardware is not None and s.hardware.rig_id == rig_id
                     and self.scheduler.has(s)), None)

    def _close_later(self, board: Any, *, estop: bool = False) -> None:
        future = asyncio.ensure_future(asyncio.to_thread(close_board, board, estop=estop))
        self._closing.add(future)
        future.add_done_callback(self._closing.discard)

    def _let_go(self, session: LiveSession, *, estop: bool = False) -> None:
        """Take a hardware session's board out of the scheduler and close it (caller holds the lock); the
        link's last figures go into the recording's log, so the run keeps its jitter."""
        board = self.scheduler.drop(session)
        if board is None:
            return
        session.link = link_of(board) or session.link
        if session.link and session.hardware is not None:
            self.rig_links[session.hardware.rig_id] = session.link
        session.log("link", message=link_summary(session.link),
                                          link=session.link)
        self._close_later(board, estop=estop)

    def rig_session(self, rig_id: int) -> LiveSession | None:
        """The session driving hardware rig ``rig_id`` now."""
        return self._holder(rig_id)

    async def end_rig_use(self, rig_id: int, message: str, *, estop: bool = False, event: str = "preempt",
                          removed: bool = False) -> LiveSession | None:
        """Stop whatever session drives the rig (pre-empted, e-stopped, ``removed``), with ``message``."""
        async with self.scheduler.lock:
            session = self._holder(rig_id)
            if session is None and rig_id in self._opening:  # stopped while its board is being opened
                self._cancel_open[rig_id] = (message, estop)
                session = self.sessions.get(self._opening[rig_id])
            if removed:
                self.rig_links.pop(rig_id, None)
                for s in self.sessions.values():
                    if s.hardware is not None and s.hardware.rig_id == rig_id:
                        s.hardware = dataclasses.replace(s.hardware, removed=True)
            if session is not None and session.status == "running":
                self._halt(session, "stopped", message, event, estop=estop)
                self._persist_later(session)
        return session

    async def estop_rig(self, rig_id: int, binding: HardwareBinding, message: str) -> LiveSession | None:
        """E-stop: the session's board if one drives the rig, else a connection of its own for the command."""
        session = await self.end_rig_use(rig_id, message, estop=True, event="estop")
        if session is None:
            config = self.kinds["fractional"].config(self.kinds["fractional"].settings.defaults())
            board = await asyncio.to_thread(open_board, binding, config, self.settings.rig_link_timeout_s)
            await asyncio.to_thread(close_board, board, estop=True)
        return session


    async def _watch_boards(self, now_mono: float) -> None:
        """Each second: read every board's link figures; stop a rig whose booking has ended or whose
        student's last page has been gone for ``rig_unwatched_stop_s``."""
        boards = [s for s in self.sessions.values() if s.hardware is not None and s.status == "running"]
        if not boards:
            return
        wall = _now()
        gone_s = self.settings.rig_unwatched_stop_s
        async with self.scheduler.lock:
            for s in boards:
                if s.status != "running" or s.hardware is None:
                    continue
                s.link = link_of(self.scheduler.batch_of(s)) or s.link
                if s.link:
                    self.rig_links[s.hardware.rig_id] = s.link
                ends = s.hardware.booking_ends_at
                if ends is not None and wall >= ends:
                    self._halt(s, "stopped", f"Your booked slot of {s.hardware.rig_name} ended at "
                                             f"{ends:%H:%M} UTC: the rig is stopped (motor off, brake released) "
                                             f"and your recording is kept.", "booking_end")
                elif s.subscribers == 0 and now_mono - s.last_activity > gone_s:
                    self._halt(s, "stopped", f"Stopped: no page of yours has shown this rig for {gone_s:g} s, so "
                                             f"the rig is stopped (motor off, brake released); the recording is "
                                             f"kept.", "unwatched")
                else:
                    continue
                self._persist_later(s)

