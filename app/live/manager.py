"""The live-session manager (``app.state.live``): every session of the server,
the limits, and the only code that changes a session's status or setup."""

from __future__ import annotations

import asyncio
import logging
import secrets
import time
import uuid
from concurrent.futures import ThreadPoolExecutor
from datetime import UTC, datetime
from typing import Any

import numpy as np

from ..db import Database
from ..errors import InvalidInput, LimitReached
from ..settings import Settings
from .engines import Engine, load_engines
from .recording import Recording
from .scheduler import Scheduler, StepResult
from .session import LiveSession, Status
from .store import SessionStore

log = logging.getLogger(__name__)


def deep_merge(base: dict[str, Any], patch: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in patch.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = value
    return out


def _now() -> datetime:
    return datetime.now(UTC)


class LiveManager:
    def __init__(self, settings: Settings, db: Database):
        self.settings = settings
        self.engines, self.unavailable = load_engines()
        self.sessions: dict[str, LiveSession] = {}
        self.store = SessionStore(db)
        self.scheduler = Scheduler(settings.tick_s, self._after_tick, self._every_second)
        # One thread for database writes keeps them in the order they were made.
        self._db_thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="dynolab-db")
        self._pending: set[asyncio.Future] = set()
        self._last_sync = time.monotonic()
        # Creates under way per owner: counted against the session limit from the first line of
        # create(), before its first await, so concurrent creates cannot all pass the check.
        self._creating: dict[int, int] = {}

    # Life cycle.

    async def start(self) -> None:
        for rec, owner_name, course_name in await self._db(self.store.load_all):
            self._restore(rec, owner_name, course_name)
        await self._db(self.store.save_many, [s.snapshot() for s in self.sessions.values()])
        await self.scheduler.run_in_engine(self._warm_up)
        self.scheduler.start()

    async def stop(self) -> None:
        await self.scheduler.stop()
        for s in self.sessions.values():
            if s.status == "running":
                s.status, s.message = "stopped", "The server shut down; the recording is kept."
                s.recording.log(self._event(s, "stop", message=s.message))
                s.changed()
            s.recording.close()
        if self._pending:
            await asyncio.gather(*self._pending, return_exceptions=True)
        await self._db(self.store.save_many, [s.snapshot() for s in self.sessions.values()])
        self._db_thread.shutdown(wait=True)

    def _warm_up(self) -> None:
        """Load the compiled kernels now, not on a student's first run."""
        for engine in self.engines.values():
            setup = engine.setup_model()
            engine.new_batch([engine.build(setup)], np.random.default_rng(0)).advance(2)

    def _restore(self, rec: Any, owner_name: str, course_name: str | None) -> None:
        engine = self.engines.get(rec.rig)
        if engine is None:
            log.warning("session %s is of rig %s, which this server cannot run; left out", rec.id, rec.rig)
            return
        message = rec.message
        try:
            setup = engine.validate(rec.setup)
        except InvalidInput as exc:
            setup = engine.setup_model()
            message = f"The stored setup is no longer valid ({exc.message}); the defaults were put back."
        recording = Recording(self.settings.recordings_dir / rec.id, engine.columns)
        status: Status = rec.status if rec.status in ("stopped", "faulted") else "stopped"
        session = LiveSession(id=rec.id, owner_id=rec.owner_id, owner_name=owner_name, course_id=rec.course_id,
                              course_name=course_name, name=rec.name, engine=engine, setup=setup, seed=rec.seed,
                              status=status, message=message, created_at=rec.created_at,
                              updated_at=rec.updated_at, recording=recording)
        if rec.status == "running":
            session.message = (f"The server stopped while this rig ran; its recording is kept "
                               f"({recording.count} samples). Run starts the rig again from rest.")
            recording.log(self._event(session, "restart", message=session.message))
        session.load_last_row()
        self.sessions[session.id] = session

    # Queries.

    def get(self, session_id: str) -> LiveSession | None:
        return self.sessions.get(session_id)

    def visible_to(self, user: Any) -> list[LiveSession]:
        """Own sessions; an instructor also sees every session of the course."""
        return [s for s in self.sessions.values()
                if s.owner_id == user.id
                or (user.role == "instructor" and user.course_id is not None and s.course_id == user.course_id)]

    def running_of(self, owner_id: int) -> list[LiveSession]:
        return [s for s in self.sessions.values() if s.owner_id == owner_id and s.status == "running"]

    def engine(self, rig: str) -> Engine:
        engine = self.engines.get(rig)
        if engine is None:
            raise InvalidInput(self.unavailable.get(rig, f"unknown rig {rig!r}"), field="rig",
                               code="rig_unavailable")
        return engine

    def stats(self) -> dict[str, Any]:
        st = self.scheduler.stats
        return {"now_s": time.time(), "sessions": len(self.sessions), "running": self.scheduler.running,
                "groups": len(self.scheduler.groups), "ticks": st.ticks, "late_ticks": st.late_ticks,
                "mean_step_ms": 1e3 * st.step_s / st.ticks if st.ticks else 0.0, "step_s_total": st.step_s,
                "max_step_ms": 1e3 * st.max_step_s,
                "dropped_s": sum(g.dropped_s for g in self.scheduler.groups.values()),
                "streams": sum(s.subscribers for s in self.sessions.values()),
                "groups_detail": [{"rig": rig, "sample_period_s": dt, "members": len(g.members),
                                   "steps": g.steps, "dropped_s": g.dropped_s}
                                  for (rig, dt), g in self.scheduler.groups.items()]}

    # Commands.

    async def create(self, user: Any, rig: str, name: str, sections: dict[str, Any], run: bool) -> LiveSession:
        engine = self.engine(rig)
        # No await between the count and the reservation: the event loop makes them one step.
        if user.role == "student":
            owned = sum(1 for s in self.sessions.values() if s.owner_id == user.id)
            owned += self._creating.get(user.id, 0)
            if owned >= self.settings.max_sessions_per_student:
                raise LimitReached(f"You have {owned} sessions, the most a student may keep; delete one first.")
        self._creating[user.id] = self._creating.get(user.id, 0) + 1
        try:
            return await self._create(user, engine, name, sections, run)
        finally:
            self._creating[user.id] -= 1
            if not self._creating[user.id]:
                del self._creating[user.id]

    async def _create(self, user: Any, engine: Engine, name: str, sections: dict[str, Any],
                      run: bool) -> LiveSession:
        rig = engine.rig
        setup = self._validated(engine, deep_merge(engine.defaults(), sections))
        if run:
            self._check_can_run(user)
        config = await asyncio.to_thread(engine.build, setup)
        seed = secrets.randbits(62)
        batch = await asyncio.to_thread(engine.new_batch, [config], np.random.default_rng(seed))
        session_id = uuid.uuid4().hex
        header = {"session": session_id, "rig": rig, "owner": user.username, "course": user.course_name,
                  "created_at": _now().isoformat(), "seed": seed}
        recording = await asyncio.to_thread(Recording.create, self.settings.recordings_dir / session_id,
                                            engine.columns, header)
        now = _now()
        session = LiveSession(id=session_id, owner_id=user.id, owner_name=user.username, course_id=user.course_id,
                              course_name=user.course_name, name=name, engine=engine, setup=setup, seed=seed,
                              status="stopped", message="", created_at=now, updated_at=now, recording=recording)
        session.batch, session.config = batch, config
        recording.log(self._event(session, "setup", setup=setup.model_dump(mode="json")))
        self.sessions[session_id] = session
        if run:
            try:
                await self._run(session, user)
            except BaseException:
                # A create that is refused (the run limit, reached meanwhile) leaves nothing behind.
                await self.delete(session, saved=False)
                raise
        await self._db(self.store.save, session.snapshot())
        return session

    async def update(self, session: LiveSession, user: Any, sections: dict[str, Any], name: str | None,
                     action: str | None) -> LiveSession:
        session.touch()
        # Everything that can refuse the request is checked before anything changes:
        # a 422 (bad setup) or a 409 (run limit) leaves the session as it was.
        prepared = await self._prepare(session, sections) if sections else None
        if action == "run" and session.status != "running":
            self._check_can_run(user)
        try:
            if name is not None:
                session.name = name
            if prepared is not None:
                await self._configure(session, *prepared)
            if action == "run":
                await self._run(session, user)
            elif action == "stop" and session.status == "running":
                await self._stop(session, "stopped", "Stopped; the recording is kept.", "stop")
            elif action == "reset":
                await self._reset(session)
        finally:
            session.updated_at = _now()
            session.changed()
            await self._db(self.store.save, session.snapshot())
        return session

    async def delete(self, session: LiveSession, *, saved: bool = True) -> None:
        async with self.scheduler.lock:
            self.scheduler.leave(session)
            session.deleted = True
            self.sessions.pop(session.id, None)
        session.changed()
        # Closed here, on the loop that streams read on, so no read can meet a closed descriptor.
        session.recording.close()
        await asyncio.to_thread(session.recording.delete)
        if saved:
            await self._db(self.store.delete, session.id)

    # The pieces.

    def _validated(self, engine: Engine, data: dict[str, Any]):
        setup = engine.validate(data)
        dt = engine.sample_period_s(setup)
        if dt < self.settings.min_sample_period_s:
            raise InvalidInput(f"sample_period_s must be at least {self.settings.min_sample_period_s:g} s on a "
                               f"live rig, got {dt:g}", field="sample_period_s")
        return setup

    async def _ensure_batch(self, session: LiveSession) -> None:
        """A session restored from the database gets its rig (at rest) when first needed."""
        if session.batch is None and session.group is None:
            if session.config is None:
                session.config = await asyncio.to_thread(session.engine.build, session.setup)
            rng = np.random.default_rng(session.seed)
            session.batch = await asyncio.to_thread(session.engine.new_batch, [session.config], rng)

    async def _prepare(self, session: LiveSession, sections: dict[str, Any]) -> tuple[Any, Any]:
        """The new setup and its built rig, or the 422 that refuses them; the session is not touched."""
        setup = self._validated(session.engine, deep_merge(session.setup.model_dump(), sections))
        return setup, await asyncio.to_thread(session.engine.build, setup)

    async def _configure(self, session: LiveSession, setup: Any, config: Any) -> None:
        engine = session.engine
        await self._ensure_batch(session)
        async with self.scheduler.lock:
            moves = session.group is not None and engine.sample_period_s(setup) != session.sample_period_s
            if moves:
                self.scheduler.leave(session)
            self.scheduler.configure(session, config)
            session.set_setup(setup)
            session.config = config
            if moves:
                self.scheduler.join(session)
            session.recording.log(self._event(session, "setup", setup=setup.model_dump(mode="json")))

    async def _run(self, session: LiveSession, user: Any) -> None:
        await self._ensure_batch(session)
        async with self.scheduler.lock:
            if session.status == "running" or session.deleted:
                return
            self._check_can_run(user)
            if session.status == "faulted":
                self.scheduler.reset(session)
            self.scheduler.join(session)
            session.status, session.message = "running", ""
            session.recording.log(self._event(session, "run"))

    def _check_can_run(self, user: Any) -> None:
        instructor = user.role == "instructor"
        limit = self.settings.max_live_per_instructor if instructor else self.settings.max_live_per_student
        running = self.running_of(user.id)
        if len(running) >= limit:
            names = ", ".join(s.name or s.id for s in running[:5]) + (", …" if len(running) > 5 else "")
            raise LimitReached(f"You already have {len(running)} rigs running ({names}); "
                               f"{'an instructor' if instructor else 'a student'} may run {limit} at once. "
                               f"Stop one first.", field="action")
        if self.scheduler.running >= self.settings.max_live_total:
            raise LimitReached("The server is running as many rigs as it can; try again later.", field="action")

    async def _stop(self, session: LiveSession, status: Status, message: str, event: str) -> None:
        async with self.scheduler.lock:
            self._halt(session, status, message, event)

    def _halt(self, session: LiveSession, status: Status, message: str, event: str) -> None:
        """Stop stepping ``session`` (caller holds the lock); its state and recording stay."""
        if session.status == "running":
            self.scheduler.leave(session)
        session.status, session.message = status, message
        session.updated_at = _now()
        session.recording.log(self._event(session, event, message=message))
        session.recording.close()  # reopened on the next read: a stopped session holds no descriptor
        session.changed()

    async def _reset(self, session: LiveSession) -> None:
        await self._ensure_batch(session)
        async with self.scheduler.lock:
            self.scheduler.reset(session)
            if session.status == "faulted":
                session.status = "stopped"
            session.message = "Reset: the rig is at rest at t = 0."
            session.recording.log(self._event(session, "reset"))

    def _event(self, session: LiveSession, event: str, **extra: Any) -> dict[str, Any]:
        return {"index": session.samples, "wall": _now().isoformat(), "event": event, **extra}

    async def _db(self, fn, *args):
        return await asyncio.get_running_loop().run_in_executor(self._db_thread, fn, *args)

    def _persist_later(self, session: LiveSession) -> None:
        future = asyncio.ensure_future(self._db(self.store.save, session.snapshot()))
        self._pending.add(future)
        future.add_done_callback(self._pending.discard)

    # Called by the scheduler.

    async def _after_tick(self, results: list[StepResult]) -> None:
        halts = []
        limit_s = self.settings.max_recording_s
        for res in results:
            group = res.group
            for session, rows, bad in zip(group.members, res.rows, res.bad):
                due = group.epoch_s + (res.first_step + len(rows) - 1) * group.dt
                session.publish(session.samples, rows, due)
                if bad:
                    t = float(rows[-1, 0]) if len(rows) else float("nan")
                    halts.append((session, "faulted", "fault",
                                  f"Stopped at t = {t:.3f} s: the rig's state diverged (speed beyond 10⁶ rad/s or "
                                  f"not a number). The recording up to then is kept; change the gains or the "
                                  f"load, then reset or run again."))
                elif session.samples * group.dt >= limit_s:
                    halts.append((session, "stopped", "limit",
                                  f"Stopped: the recording reached {limit_s:g} s, the most one session keeps."))
        for session, status, event, message in halts:
            self._halt(session, status, message, event)
            self._persist_later(session)

    async def _every_second(self) -> None:
        now = time.monotonic()
        idle_s = self.settings.idle_timeout_s
        idle = [s for s in self.sessions.values()
                if s.status == "running" and s.subscribers == 0 and now - s.last_activity > idle_s]
        if idle:
            async with self.scheduler.lock:
                for s in idle:
                    if s.status == "running":
                        self._halt(s, "stopped", f"Stopped after {idle_s:g} s with nobody watching or changing "
                                                 f"it; the recording is kept.", "idle")
                        self._persist_later(s)
        every = self.settings.recording_fsync_s
        if every and now - self._last_sync >= every:
            self._last_sync = now
            running = [s.recording for s in self.sessions.values() if s.status == "running"]
            await self.scheduler.run_in_engine(lambda: [r.sync() for r in running])
