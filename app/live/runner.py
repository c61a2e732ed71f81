"""The live runner: every session's rig driven through its backend, in real time.

It owns the scheduler and the three backends (the simulator, the boards, the
students' code), and does what a rig does: take a setup, run, stop, reset,
swap its law for the student's code and back, and stop on its own when a
rule of :mod:`.stops` says so after a tick or each second. It never asks
which backend a session has. The manager (:mod:`.manager`) owns the
sessions — their creation, restore, persistence and deletion — and calls
these with the session's turn held; these two are the only code that
changes a session's status or setup.
"""

from __future__ import annotations

import asyncio
import time
from datetime import UTC, datetime
from typing import Any

from sim.batch import RigBatch
from sim.rigs import RigKind
from sim.settings import Values

from ..errors import InsufficientStorage
from ..models import User
from ..settings import Settings
from . import stops
from .backend import Closer, Simulated
from .boards import Boards, HardwareBind
from .code import Controllers
from .disk import DiskGuard
from .hardware import HardwareBinding
from .limits import RunLimits
from .quota import StorageQuota
from .recording import Recording
from .scheduler import Scheduler, StepResult
from .session import Backend, LiveSession, Status
from .store import SessionStore


class Runner:
    def __init__(self, settings: Settings, sessions: dict[str, LiveSession], store: SessionStore,
                 quota: StorageQuota, disk: DiskGuard, hardware_bind: HardwareBind, estop_kind: RigKind):
        self.settings = settings
        self.sessions = sessions
        self.store = store
        self.quota = quota
        self.disk = disk
        self.scheduler = Scheduler(settings.tick_s, self._after_tick, self._every_second)
        self.limits = RunLimits(settings, sessions, self.scheduler, quota, disk)
        #: Boards and sandboxes being closed: shutdown waits for them, so no rig is left driven.
        self.closer = Closer()
        # The three backends a session's rig can have.
        self.simulator = Simulated(self.scheduler)
        self.boards = Boards(settings, self.scheduler, sessions, hardware_bind, self.closer, estop_kind)
        #: Sessions driven by a student's own controller (sandboxed).
        self.controllers = Controllers(settings, self.scheduler, self.closer)
        self._last_sync = time.monotonic()

    def backend_for(self, hardware: HardwareBinding | None) -> Backend:
        """A new session's backend: its board if it is bound to a hardware rig, else the simulator."""
        return self.boards if hardware else self.simulator  # the one switch (HardwareBinding is never falsy)

    async def shut_down(self) -> None:
        """The server stops: every running rig stopped (the recording kept), every board and sandbox let go."""
        await self.scheduler.stop()
        for s in self.sessions.values():
            if s.status == "running":
                s.status, s.message = "stopped", "The server shut down; the recording is kept."
                if s.code is not None:
                    # Not kept across a restart: say so, or Run would quietly start the built-in law.
                    s.message += (" Your own controller was unloaded (the rig has its built-in one again): "
                                  "Run on my rig loads it again.")
                s.log("stop", message=s.message)
                s.changed()
            s.backend.close(s)  # a board stopped, its port free, and a sandbox ended, before the server goes
            s.recording.close()
        await self.closer.wait()

    # What a rig does; the caller holds the session's turn.

    async def configure(self, session: LiveSession, setup: Values, config: Any) -> None:
        await session.backend.ready(session)
        async with self.scheduler.lock:
            session.set_setup(setup)
            session.config = config
            if self.scheduler.has(session):  # a board not connected takes the setup when it next runs
                self.scheduler.configure(session, config)
            session.log("setup", setup=session.setup_json())

    async def run(self, session: LiveSession, user: User) -> None:
        if session.status == "running" or session.deleted:
            return
        opening = await session.backend.open(session, user)
        async with self.scheduler.lock:
            if opening.cancelled is not None:  # stopped (pre-empted, e-stopped) while it opened
                message, estop = opening.cancelled
                opening.discard(estop)
                session.message = message
                session.log("stop", message=message)
                session.changed()
                return
            if session.status == "running" or session.deleted:
                opening.discard(False)
                return
            try:
                self.limits.check(user)
            except BaseException:
                opening.discard(False)
                raise
            run = session.backend.join(session, opening)
            if run is None:
                return
            session.status, session.message = "running", ""
            session.log("run", **run)

    def check_can_record(self, user: User) -> None:
        """A 507 (field ``recording``) if recording would go to a user past their quota or to a full disk."""
        try:
            self.quota.check_can_run(user, self.sessions.values())
            self.disk.check_can_run()
        except InsufficientStorage as exc:
            raise InsufficientStorage(exc.message, field="recording", code=exc.code) from exc

    async def set_recording(self, session: LiveSession, on: bool) -> None:
        """Record (or stop recording) from the next tick on; the event log says from which sample."""
        async with self.scheduler.lock:  # a tick writes all of its rows or none
            if session.recording_on != on:
                session.recording_on = on
                session.log("record", on=on)

    async def stop(self, session: LiveSession, status: Status, message: str, event: str) -> None:
        async with self.scheduler.lock:
            self.halt(session, status, message, event)

    def halt(self, session: LiveSession, status: Status, message: str, event: str, *, estop: bool = False) -> None:
        """Stop stepping ``session`` (caller holds the lock); its state and recording stay.
        A board is stopped and its port let go."""
        session.status, session.message = status, message
        session.updated_at = datetime.now(UTC)
        session.log(event, message=message)
        session.backend.park(session, estop=estop)
        session.recording.close()  # reopened on the next read: a stopped session holds no descriptor
        session.changed()

    async def reset(self, session: LiveSession) -> None:
        await session.backend.ready(session)
        async with self.scheduler.lock:
            if self.scheduler.has(session):  # a board not connected is at rest already
                self.scheduler.reset(session)
            if session.status == "faulted":
                session.status = "stopped"
            # The page says "reset" for a moment; a message here would stay until the next run.
            session.message = ""
            session.log("reset")

    async def swap(self, session: LiveSession, backend: Backend, batch: RigBatch, code: str | None,
                   event: str) -> None:
        """Stop the rig and put ``batch`` in its place, at rest, driven by ``backend``; the old one lets go."""
        async with self.scheduler.lock:
            if session.status == "running":
                self.halt(session, "stopped", f"Stopped: {event}.", "stop")
            session.backend.close(session)
            session.backend, session.code = backend, code
            self.scheduler.park(session, batch)
            session.log("controller", code=code is not None)

    async def remove(self, session: LiveSession) -> None:
        """The session is deleted: its rig let go for good (a board stopped, a sandbox ended)."""
        async with self.scheduler.lock:
            session.backend.close(session)
            session.deleted = True
            self.sessions.pop(session.id, None)

    # Hardware rigs.

    def rig_session(self, rig_id: int) -> LiveSession | None:
        """The session driving hardware rig ``rig_id`` now."""
        return self.boards.holder(rig_id)

    async def end_rig_use(self, rig_id: int, message: str, *, estop: bool = False, event: str = "preempt",
                          removed: bool = False, booking: int | None = None) -> LiveSession | None:
        """Stop whatever session drives the rig (pre-empted, e-stopped, ``removed``; ``booking``: only if it
        runs on that booking), with ``message``."""
        async with self.scheduler.lock:
            session = self.boards.driving(rig_id, message, estop, booking)
            if removed:
                self.boards.removed(rig_id)
            if session is not None and session.status == "running":
                self.halt(session, "stopped", message, event, estop=estop)
                self.store.save_later(session)
        return session

    async def estop_rig(self, rig_id: int, binding: HardwareBinding, message: str) -> LiveSession | None:
        """E-stop: the session's board if one drives the rig, else a connection of its own for the command."""
        session = await self.end_rig_use(rig_id, message, estop=True, event="estop")
        if session is None:
            await self.boards.estop_unheld(binding)
        return session

    # Called by the scheduler.

    async def _after_tick(self, results: list[StepResult]) -> None:
        halts, disk_full = stops.after_tick(results, self.settings.max_recording_s)
        self._halt_all(halts)
        if disk_full:
            self.disk.release_reserve()
            self._halt_all(stops.disk_full(list(self.scheduler.groups.values())))

    def _halt_all(self, halts: list[stops.Halt]) -> None:
        """Stop each running session of ``halts`` (caller holds the lock) and save it."""
        for session, status, message, event in halts:
            if session.status == "running":
                self.halt(session, status, message, event)
                self.store.save_later(session)

    async def _every_second(self) -> None:
        now = time.monotonic()
        async with self.scheduler.lock:
            self._halt_all(stops.idle(self.sessions.values(), now, self.settings.idle_timeout_s))
            self._halt_all(self.boards.watch(now))
            self._halt_all(stops.over_quota(self.quota, self.sessions.values()))
            self.controllers.sandboxes.release_idle(now)
        if self.disk.spent:
            await asyncio.to_thread(self.disk.take_reserve)
        every = self.settings.recording_fsync_s
        if every and now - self._last_sync >= every:
            self._last_sync = now
            running = [s.recording for s in self.sessions.values() if s.status == "running"]
            await self.scheduler.run_in_engine(_sync_all, running)


def _sync_all(recordings: list[Recording]) -> None:
    for r in recordings:
        r.sync()
