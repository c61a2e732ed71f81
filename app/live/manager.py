"""The live-session manager (``app.state.live``): every session of the server —
created, restored, listed, changed, deleted and kept in the database — and the
limits on how many a student keeps.

What a session's rig does (run, stop, setups, resets, the student's code, the
stops after a tick) is the runner's (:mod:`.runner`), through the session's
backend (:class:`~app.live.session.Backend`: the simulator, a registered board
or the student's own code, picked at create); the manager holds the session's
turn while it asks, and never asks which backend a session has."""

from __future__ import annotations

import asyncio
import logging
import secrets
import time
import uuid
from collections.abc import Callable
from datetime import UTC, datetime
from typing import Any

import numpy as np

from sim.errors import SettingError
from sim.rigs import RIGS, RigKind
from sim.settings import Values

from ..db import Database
from ..errors import Conflict, InsufficientStorage, InvalidInput, LimitReached, NotFound
from ..models import HardwareRig, SessionRecord, User
from ..settings import Settings
from ..sockets import SocketLimits
from .boards import HardwareBind
from .code import CodeBatch
from .disk import DiskGuard, megabytes
from .hardware import HardwareBinding
from .quota import StorageQuota, storage_rate, stored_bytes
from .recording import Recording
from .runner import Runner
from .session import LabBench, LiveSession, Status, recorded_columns
from .store import SessionStore

log = logging.getLogger(__name__)
# uvicorn's own logger: configured by `dynolab serve`, so these lines show next to "Waiting for application startup".
server_log = logging.getLogger("uvicorn.error")


def _now() -> datetime:
    return datetime.now(UTC)


def _check_locked(lab: LabBench, before: Values, after: Values) -> None:
    for path in sorted(lab.locked):
        if after.get(path) != before.get(path):
            raise InvalidInput(f"{path}: set by the lab {lab.lab_id}; a lab session cannot change it", field=path)


#: The locked and the hidden paths of a lab's sessions, by lab id (the app's: the sheets are in the database).
LabLocks = Callable[[str], tuple[frozenset[str], frozenset[str]]]


def _no_labs(lab_id: str) -> tuple[frozenset[str], frozenset[str]]:
    return frozenset(), frozenset()


def _admits(kind: RigKind, changes: dict[str, Any]) -> bool:
    """Whether each of ``changes`` is a value of one of ``kind``'s settings (checks between them aside)."""
    try:
        kind.settings.merge(changes)
    except SettingError:
        return False
    return True


class LiveManager:
    def __init__(self, settings: Settings, db: Database, *, lab_locks: LabLocks = _no_labs,
                 hardware_bind: HardwareBind | None = None):
        self.settings = settings
        self.kinds: dict[str, RigKind] = dict(RIGS)
        self.sessions: dict[str, LiveSession] = {}
        self.store = SessionStore(db)
        self.sockets = SocketLimits(settings.max_streams_per_user, settings.max_streams_per_session)
        self.disk = DiskGuard(settings.data_dir, settings.disk_free_floor_bytes, settings.disk_reserve_bytes)
        self.quota = StorageQuota(settings.storage_quota_per_student_bytes)
        #: Drives every session's rig through its backend (it holds the scheduler and the backends).
        self.runner = Runner(settings, self.sessions, self.store, self.quota, self.disk,
                             hardware_bind or _no_hardware, self.kinds["fractional"])
        # A PATCH and a DELETE of one session take turns: a delete waits for a change in
        # flight and a change that comes after it finds the session gone (404).
        self._turns: dict[str, asyncio.Lock] = {}
        # Creates under way per owner: counted against the session limit from the first line of
        # create(), before its first await, so concurrent creates cannot all pass the check.
        self._creating: dict[int, int] = {}
        self.lab_locks = lab_locks

    # Life cycle.

    async def start(self) -> None:
        for rec, owner_name, course_name, rig in await self.store.load_all():
            self._restore(rec, owner_name, course_name, rig)
        await self.store.save_all(self.sessions.values())
        # Said before the pause: the first start on a machine compiles the kernels, silently otherwise.
        server_log.info("Compiling the rig kernels, once, ~15 s (later starts load them from the cache)…")
        began = time.monotonic()
        await self.runner.scheduler.run_in_engine(self._warm_up)
        if not await asyncio.to_thread(self.disk.take_reserve):
            log.warning("no room for the %s disk reserve in %s", megabytes(self.disk.reserve_bytes),
                        self.settings.data_dir)
        server_log.info("Rig kernels ready in %.1f s.", time.monotonic() - began)
        self.runner.scheduler.start()

    async def stop(self) -> None:
        await self.runner.shut_down()
        await self.store.flush()
        await self.store.save_all(self.sessions.values())
        self.store.close()

    def _warm_up(self) -> None:
        """Load the compiled kernels now, not on a student's first run."""
        for kind in self.kinds.values():
            kind.batch([kind.config(kind.settings.defaults())], np.random.default_rng(0)).advance(2)

    def _restore(self, rec: SessionRecord, owner_name: str, course_name: str | None,
                 rig: HardwareRig | None = None) -> None:
        kind = self.kinds.get(rec.rig)
        if kind is None:
            log.warning("session %s is of rig %s, which this server cannot run; left out", rec.id, rec.rig)
            return
        message = rec.message
        try:
            setup = kind.validate(rec.setup)
        except SettingError as exc:
            setup = kind.settings.defaults()
            message = f"The stored setup is no longer valid ({exc}); the defaults were put back."
        directory = self.settings.recordings_dir / rec.id
        columns = tuple(Recording.header_of(directory).get("columns") or kind.columns)
        if not set(columns) <= set(kind.columns):  # a rig whose columns were renamed since: read it as before
            columns = kind.columns
        recording = Recording(directory, columns)
        status: Status = "faulted" if rec.status == "faulted" else "stopped"
        binding = HardwareBinding(rig.id, rig.name, rig.address) if rig is not None else None
        session = LiveSession(id=rec.id, owner_id=rec.owner_id, owner_name=owner_name, course_id=rec.course_id,
                              course_name=course_name, name=rec.name, kind=kind, setup=setup, seed=rec.seed,
                              status=status, message=message, created_at=rec.created_at,
                              updated_at=rec.updated_at, recording=recording,
                              backend=self.runner.backend_for(binding), recording_on=recording.was_recording(),
                              history_s=self.settings.history_s,
                              history_max_bytes=self.settings.history_max_bytes)
        if rec.status == "running":
            session.message = (f"The server stopped while this rig ran; its recording is kept "
                               f"({recording.count} samples). Run starts the rig again from rest.")
            session.log("restart", message=session.message)
        session.hardware = binding
        if rec.lab_id:
            locked, hidden = self.lab_locks(rec.lab_id)
            session.lab = LabBench(rec.lab_id, setup, locked, hidden)
        session.load_last_row()
        self.sessions[session.id] = session

    # Queries.

    def get(self, session_id: str) -> LiveSession | None:
        return self.sessions.get(session_id)

    def visible_to(self, user: User) -> list[LiveSession]:
        """Own sessions; an instructor also sees every session of the course."""
        return [s for s in self.sessions.values()
                if s.owner_id == user.id
                or (user.role == "instructor" and user.course_id is not None and s.course_id == user.course_id)]

    def storage(self, user: User) -> dict[str, Any]:
        """What ``user`` has recorded, their quota (``None``: none) and whether rigs may start."""
        try:
            self.disk.check_can_run()
            disk_ok = True
        except InsufficientStorage:
            disk_ok = False
        return {"used_bytes": stored_bytes(self.sessions.values(), user.id), "quota_bytes": self.quota.of(user),
                "disk_ok": disk_ok, **storage_rate(self.sessions.values(), user.id, self.quota.of(user))}

    def kind(self, rig: str) -> RigKind:
        kind = self.kinds.get(rig)
        if kind is None:
            raise InvalidInput(f"unknown rig {rig!r}; choose one of {', '.join(self.kinds)}", field="rig")
        return kind

    def stats(self) -> dict[str, Any]:
        scheduler = self.runner.scheduler
        st = scheduler.stats
        return {"now_s": time.time(), "sessions": len(self.sessions), "running": scheduler.running,
                "groups": len(scheduler.groups), "ticks": st.ticks, "late_ticks": st.late_ticks,
                "mean_step_ms": 1e3 * st.step_s / st.ticks if st.ticks else 0.0, "step_s_total": st.step_s,
                "max_step_ms": 1e3 * st.max_step_s,
                "dropped_s": sum(g.dropped_s for g in scheduler.groups.values()),
                "streams": sum(s.subscribers for s in self.sessions.values()),
                "groups_detail": [{"rig": rig, "sample_period_s": dt, "members": len(g.members),
                                   "steps": g.steps, "dropped_s": g.dropped_s}
                                  for (rig, dt, _), g in scheduler.groups.items()]}

    # Commands.


    async def create(self, user: User, rig: str, name: str, changes: dict[str, Any], run: bool,
                     lab: LabBench | None = None, hardware: HardwareBinding | None = None,
                     recording: bool | None = None) -> LiveSession:
        kind = self.kind(rig)
        # No await between the count and the reservation: the event loop makes them one step.
        if user.role == "student":
            owned = sum(1 for s in self.sessions.values() if s.owner_id == user.id)
            owned += self._creating.get(user.id, 0)
            if owned >= self.settings.max_sessions_per_student:
                raise LimitReached(f"You have {owned} sessions, the most a student may keep; delete one first.")
        self._creating[user.id] = self._creating.get(user.id, 0) + 1
        reserved = [True]

        def release() -> None:
            # Once: when the session joins self.sessions (from then on it counts there), or when the create fails.
            if reserved[0]:
                reserved[0] = False
                self._creating[user.id] -= 1
                if not self._creating[user.id]:
                    del self._creating[user.id]

        try:
            # A lab session records from the start (its tasks read the recording); a bench only on Record.
            record = recording if recording is not None else lab is not None
            return await self._create(user, kind, name, changes, run, lab, hardware, release, record)
        finally:
            release()

    async def _create(self, user: User, kind: RigKind, name: str, changes: dict[str, Any], run: bool,
                      lab: LabBench | None, hardware: HardwareBinding | None,
                      release: Callable[[], None], record: bool) -> LiveSession:
        rig = kind.name
        setup = self._validated(kind, changes, lab.base if lab else None)
        if lab is not None:
            _check_locked(lab, lab.base, setup)
        if run:
            self.runner.limits.check(user)
        config = await asyncio.to_thread(kind.config, setup)
        seed = secrets.randbits(62)
        session_id = uuid.uuid4().hex
        header = {"session": session_id, "rig": rig, "owner": user.username, "course": user.course_name,
                  "created_at": _now().isoformat(), "seed": seed,
                  **({"hardware": hardware.rig_name} if hardware else {})}
        recording = await asyncio.to_thread(Recording.create, self.settings.recordings_dir / session_id,
                                            recorded_columns(kind, setup), header)
        now = _now()
        session = LiveSession(id=session_id, owner_id=user.id, owner_name=user.username, course_id=user.course_id,
                              course_name=user.course_name, name=name, kind=kind, setup=setup, seed=seed,
                              status="stopped", message="", created_at=now, updated_at=now, recording=recording,
                              backend=self.runner.backend_for(hardware), history_s=self.settings.history_s,
                              history_max_bytes=self.settings.history_max_bytes)
        session.config = config
        session.hardware = hardware
        session.lab = lab
        await session.backend.ready(session)
        session.log("setup", setup=session.setup_json())
        if record:
            await self.runner.set_recording(session, True)
        self.sessions[session_id] = session
        release()  # counted in self.sessions now, not twice while it starts and saves
        if run:
            try:
                await self.runner.run(session, user)
            except BaseException:
                # A create that is refused (the run limit, reached meanwhile) leaves nothing behind.
                await self.delete(session, saved=False)
                raise
        await self.store.save(session)
        return session

    def _turn(self, session: LiveSession) -> asyncio.Lock:
        return self._turns.setdefault(session.id, asyncio.Lock())

    async def update(self, session: LiveSession, user: User, changes: dict[str, Any] | None, name: str | None,
                     action: str | None, recording: bool | None = None) -> LiveSession:
        async with self._turn(session):
            if session.deleted:
                raise NotFound(f"No session {session.id}.")
            session.touch()
            # Everything that can refuse the request is checked before anything changes:
            # a 422 (bad setup) or a 409 (run limit) leaves the session as it was.
            prepared = await self._prepare(session, changes) if changes is not None else None
            if action == "run" and session.status != "running":
                self.runner.limits.check(user)
            if recording and not session.recording_on:
                self.runner.check_can_record(user)
            try:
                if name is not None:
                    session.name = name
                if prepared is not None:
                    await self.runner.configure(session, *prepared)
                if recording is not None:
                    await self.runner.set_recording(session, recording)
                if action == "run":
                    await self.runner.run(session, user)
                elif action == "stop" and session.status == "running":
                    await self.runner.stop(session, "stopped", "Stopped; the recording is kept.", "stop")
                elif action == "reset":
                    await self.runner.reset(session)
            finally:
                session.updated_at = _now()
                session.changed()
                await self.store.save(session)
        return session

    async def delete(self, session: LiveSession, *, saved: bool = True) -> None:
        async with self._turn(session):
            if session.deleted:
                raise NotFound(f"No session {session.id}.")
            await self.runner.remove(session)  # a board stopped and let go, a sandbox ended
            session.changed()
            # Closed here, on the loop that streams read on, so no read can meet a closed descriptor.
            session.recording.close()
            await asyncio.to_thread(session.recording.delete)
            if saved:
                await self.store.delete(session.id)
        self._turns.pop(session.id, None)

    async def rebase_lab(self, lab_id: str, variants: dict[int, Values], paths: frozenset[str]) -> int:
        """Put each student's new variant (``variants``: owner id → their drawn values of ``paths``) on their
        open sessions of lab ``lab_id``, after an instructor redrew the course's variants: a session kept on
        the old draw would measure a rig the grader no longer knows. A running rig is stopped first and each
        is reset to rest on the new values; returns how many sessions were rebased."""
        count = 0
        benches = [s for s in self.sessions.values() if s.lab and s.lab.lab_id == lab_id and s.owner_id in variants]
        for session in benches:
            async with self._turn(session):
                if session.deleted:
                    continue
                drawn = {p: v for p, v in variants[session.owner_id].items() if p in paths}
                setup = self._validated(session.kind, drawn, session.setup)
                config = await asyncio.to_thread(session.kind.config, setup)
                said = "Your instructor drew the lab's variants anew: the rig was reset onto your new one."
                if session.status == "running":
                    await self.runner.stop(session, "stopped", said, "stop")
                await self.runner.configure(session, setup, config)
                await self.runner.reset(session)
                session.message = said
                session.updated_at = _now()
                session.changed()
                await self.store.save(session)
                count += 1
        return count

    # The student's own controller.

    async def load_code(self, session: LiveSession, user: User, code: str, run: bool) -> CodeBatch:
        """Stop the rig and put the student's controller in place of its law, at rest; run it if asked."""
        if session.hardware is not None:  # 409: the session's state (its rig), not the request, refuses it
            raise Conflict("code: a controller of your own drives a simulated rig only (a board runs its own "
                               "loop)", field="code")
        code = self.runner.controllers.check(session, code)
        async with self._turn(session):
            if session.deleted:
                raise NotFound(f"No session {session.id}.")
            session.touch()
            if run and session.status != "running":
                self.runner.limits.check(user)
            batch = await self.runner.controllers.start(session, code)
            await self.runner.swap(session, self.runner.controllers, batch, batch.code, "controller loaded")
            if run:
                await self.runner.run(session, user)
            session.changed()
            await self.store.save(session)
        return batch

    async def unload_code(self, session: LiveSession) -> None:
        """Give the rig back its built-in law, at rest."""
        async with self._turn(session):
            if session.deleted:
                raise NotFound(f"No session {session.id}.")
            if self.runner.controllers.of(session) is None:
                return
            batch = await asyncio.to_thread(self.runner.simulator.build, session)
            await self.runner.swap(session, self.runner.simulator, batch, None, "built-in controller")
            session.changed()
            await self.store.save(session)

    # The pieces.

    def _validated(self, kind: RigKind, changes: dict[str, Any], base: Values | None) -> Values:
        """Sim's rule for the rig, then what a live server adds; errors name the setting's path."""
        setup = kind.validate(changes, base)
        dt = kind.sample_period_s(setup)
        if dt < self.settings.min_sample_period_s:
            raise InvalidInput(f"rig.sample_period_s: must be at least {self.settings.min_sample_period_s:g} s on "
                               f"a live rig, got {dt:g}", field="rig.sample_period_s")
        if kind.name == "fractional" and setup["controller.kind"] == "rc":
            samples = float(str(setup["controller.rc.period_s"])) / dt
            if samples > self.settings.max_rc_memory_samples:
                raise InvalidInput(f"controller.rc.period_s: the period may span at most "
                                   f"{self.settings.max_rc_memory_samples} samples on a live rig, got {samples:.0f}",
                                   field="controller.rc.period_s")
        return setup

    async def _prepare(self, session: LiveSession, changes: dict[str, Any]) -> tuple[Values, Any]:
        """The new setup and its built rig, or the 422 that refuses them; the session is not touched."""
        kind = session.kind
        try:
            setup = self._validated(kind, changes, session.setup)
        except SettingError as exc:
            # The document admits any rig's setup in a PATCH; the session's rig (its state) decides which. A
            # setup another rig would take, each value on its own, is refused by the session (409), not the form.
            other = next((k.name for k in RIGS.values() if k.name != kind.name and _admits(k, changes)), None)
            if other is not None:
                raise Conflict(f"{exc}: this is a setup of the {other} rig, and this session's rig is the "
                               f"{kind.name} rig", field=exc.path) from None
            raise
        if session.lab is not None:
            _check_locked(session.lab, session.setup, setup)
        return setup, await asyncio.to_thread(session.kind.config, setup)

    # Called by the scheduler.


def _no_hardware(rig_id: int, user: User) -> HardwareBinding:
    raise NotFound(f"No hardware rig {rig_id}.")


