"""The board backend: sessions that drive registered hardware rigs.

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

import numpy as np

from sim.rigs import RigKind

from ..errors import Conflict
from ..models import User
from ..settings import Settings
from .backend import Closer
from .hardware import HardwareBinding, close_board, link_of, link_summary, open_board
from .scheduler import Scheduler
from .session import LiveSession, Opening
from .stops import Halt

#: The rig and the caller's booking on now, or the 4xx that refuses them (the app's, from the database).
HardwareBind = Callable[[int, User], HardwareBinding]


def binding_of(session: LiveSession) -> HardwareBinding:
    if session.hardware is None:
        raise ValueError(f"session {session.id} is not bound to a hardware rig")
    return session.hardware


class Boards:
    """The board backend of every hardware session, and which session holds which rig's board."""

    group_tag: str | None = "hw"
    #: A board's rows are measurements: the model's θ, ω are NaN by design, its faults come through faulted().
    measured = True

    def __init__(self, settings: Settings, scheduler: Scheduler, sessions: dict[str, LiveSession],
                 bind: HardwareBind, closer: Closer, estop_kind: RigKind):
        self.settings = settings
        self.scheduler = scheduler
        self.sessions = sessions
        self.bind = bind
        self.closer = closer
        #: The rig whose default setup an e-stop's own connection is opened with.
        self.estop_kind = estop_kind
        #: Each hardware rig's board link as its last session left it (state, fault, jitter), by rig id.
        self.rig_links: dict[int, dict[str, Any]] = {}
        #: The session connected to each rig's board, by rig id (its board parked or running in the scheduler).
        self._held: dict[int, LiveSession] = {}
        #: Rigs whose board a session is opening now (by rig id: the session's id), and what stopped them meanwhile.
        self._opening: dict[int, str] = {}
        self._cancel_open: dict[int, tuple[str, bool]] = {}

    def holder(self, rig_id: int) -> LiveSession | None:
        """The session connected to the board of rig ``rig_id``, if any."""
        return self._held.get(rig_id)

    # The backend.

    async def ready(self, session: LiveSession) -> None:
        """Nothing: a board is connected only while its session runs, so a stopped session leaves the rig free."""

    async def open(self, session: LiveSession, user: User) -> Opening:
        """The caller's booking must be on now, and no other session may hold the rig."""
        bound = binding_of(session)
        if bound.removed:
            raise Conflict(f"The rig {bound.rig_name} was removed by your instructor; this session keeps "
                           f"its recording but cannot run again.", field="action")
        binding = await asyncio.to_thread(self.bind, bound.rig_id, user)
        holder = self.holder(binding.rig_id)
        if holder is not None and holder is not session:
            which = f"your session {holder.name or holder.id}" if holder.owner_id == user.id else "another session"
            raise Conflict(f"The rig {binding.rig_name} is already driven by {which}; stop that one first.",
                           field="action")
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
        return Opening(board, from_rest=True, cancelled=self._cancel_open.pop(rig_id, None),
                       discard=lambda estop: self.closer.later(close_board, board, estop=estop))

    def join(self, session: LiveSession, opening: Opening) -> dict[str, Any] | None:
        binding = binding_of(session)
        if self.holder(binding.rig_id) not in (None, session) or opening.batch is None:
            opening.discard(False)
            return None
        self.scheduler.park(session, opening.batch)
        self.scheduler.join(session)
        self._held[binding.rig_id] = session
        session.link = link_of(opening.batch)
        # A board connected afresh starts its clock at 0: a new segment of the recording.
        return {"from_rest": True, "hardware": binding.rig_name}

    def park(self, session: LiveSession, *, estop: bool = False) -> None:
        """Take the board out of the scheduler and close it; the link's last figures go into the recording's
        log, so the run keeps its jitter."""
        board = self.scheduler.drop(session)
        if board is None:
            return
        binding = binding_of(session)
        if self._held.get(binding.rig_id) is session:
            del self._held[binding.rig_id]
        session.link = link_of(board) or session.link
        if session.link:
            self.rig_links[binding.rig_id] = session.link
        session.log("link", message=link_summary(session.link), link=session.link)
        self.closer.later(close_board, board, estop=estop)

    def close(self, session: LiveSession) -> None:
        self.park(session)

    def fault(self, session: LiveSession, rows: np.ndarray) -> str:
        t = session.t_s or 0.0
        link = link_of(self.scheduler.batch_of(session))
        fault = (link or {}).get("fault") or "the board reported a fault"
        return (f"Stopped at t = {t:.3f} s: {fault}. The rig is safe (motor off, brake released) and the "
                f"recording up to then is kept; press Start to reconnect.")

    # The rigs.

    def driving(self, rig_id: int, message: str, estop: bool, booking: int | None = None) -> LiveSession | None:
        """*lock*: the session driving rig ``rig_id`` (``booking``: only if it runs on that booking); one still
        opening the board is told to stop (``message``, ``estop``) as soon as it answers."""
        session = self.holder(rig_id)
        if booking is not None:
            return session if session is not None and binding_of(session).booking_id == booking else None
        if session is None and rig_id in self._opening:
            self._cancel_open[rig_id] = (message, estop)
            session = self.sessions.get(self._opening[rig_id])
        return session

    def removed(self, rig_id: int) -> None:
        """The instructor removed the rig: its sessions keep their recordings but run no more."""
        self.rig_links.pop(rig_id, None)
        for s in self.sessions.values():
            if s.backend is self and binding_of(s).rig_id == rig_id:
                s.hardware = dataclasses.replace(binding_of(s), removed=True)

    async def estop_unheld(self, binding: HardwareBinding) -> None:
        """An e-stop of a rig no session drives: a connection of its own for the command."""
        config = self.estop_kind.config(self.estop_kind.settings.defaults())
        board = await asyncio.to_thread(open_board, binding, config, self.settings.rig_link_timeout_s)
        await asyncio.to_thread(close_board, board, estop=True)

    def watch(self, now_mono: float) -> list[Halt]:
        """*lock*, each second: read every board's link figures; the sessions to stop, whose booking has ended
        or whose student's last page has been gone for ``rig_unwatched_stop_s``."""
        wall = datetime.now(UTC)
        gone_s = self.settings.rig_unwatched_stop_s
        halts: list[Halt] = []
        for rig_id, s in list(self._held.items()):
            if s.status != "running":
                continue
            binding = binding_of(s)
            s.link = link_of(self.scheduler.batch_of(s)) or s.link
            if s.link:
                self.rig_links[rig_id] = s.link
            ends = binding.booking_ends_at
            if ends is not None and wall >= ends:
                halts.append((s, "stopped", f"Your booked slot of {binding.rig_name} ended at {ends:%H:%M} UTC: "
                                            f"the rig is stopped (motor off, brake released) and your recording "
                                            f"is kept.", "booking_end"))
            elif s.subscribers == 0 and now_mono - s.last_activity > gone_s:
                halts.append((s, "stopped", f"Stopped: no page of yours has shown this rig for {gone_s:g} s, so "
                                            f"the rig is stopped (motor off, brake released); the recording is "
                                            f"kept.", "unwatched"))
        return halts
