"""The bench's sandboxes: which rig holds one, which stopped rig lets its go, and a launch that never waits long.

A loaded controller is a sandboxed interpreter on a slot, a host uid of its
own, from a pool the machine shares with grading (``sandbox_slots``). A
running rig holds its sandbox; a stopped one only until it is needed: after
``sandbox_idle_s`` it goes, and at once when a launch finds the bench's
share (``bench_sandboxes``), the student's own (``max_sandboxes_per_student``)
or the machine's slots all taken; the longest-stopped goes first. With none
to let go the launch is refused at once: 503 with Retry-After
(:class:`~app.errors.SandboxesInUse`, or the launcher's
:class:`sandbox.SandboxBusy`), 409 for the student's own share.
"""

from __future__ import annotations

import asyncio
import dataclasses
from collections.abc import Callable, Mapping, Sequence
from typing import Protocol, TypeVar

import sandbox

from ..errors import SANDBOX_RETRY_S, LimitReached, SandboxesInUse, every_sandbox
from ..settings import Settings
from .backend import Closer
from .scheduler import Scheduler
from .session import LiveSession

#: How long a bench launch waits for a slot of the machine's: a student is better told at once (or given a
#: slot one of ours holds idle) than held 30 s as a grading job is.
SLOT_WAIT_S = 1.0

T = TypeVar("T")


class Holder(Protocol):
    """What is asked of a rig that may hold a sandbox (:class:`~app.live.code.CodeBatch`)."""

    #: A run is being opened on it: its sandbox stays.
    pinned: bool
    #: Since when it has stood stopped (monotonic s).
    idle_since: float

    @property
    def holds_sandbox(self) -> bool: ...

    def release(self) -> sandbox.SandboxedController:
        """Let the sandbox go; the controller, to close off the loop."""
        ...


class BenchSandboxes:
    """The sandboxes of :class:`~app.live.code.Controllers`' batches (``batches``, their ``sessions``: shared)."""

    def __init__(self, settings: Settings, scheduler: Scheduler, closer: Closer, batches: Mapping[str, Holder],
                 sessions: Mapping[str, LiveSession]):
        self.settings = settings
        self.scheduler = scheduler
        self.closer = closer
        self._batches = batches
        self._sessions = sessions
        #: Sandboxes being started, by session id → owner id: counted as held from the check on.
        self._launching: dict[str, int] = {}
        self._config: sandbox.SandboxConfig | None = None

    def held(self) -> dict[str, int]:
        """Sessions whose controller holds a sandbox (or is being given one) → their owner's id."""
        held = {sid: self._sessions[sid].owner_id for sid, b in self._batches.items() if b.holds_sandbox}
        return held | self._launching

    def release_idle(self, now: float) -> int:
        """Let go of the sandboxes of rigs stopped for ``sandbox_idle_s`` (each second); how many went."""
        idle = [sid for sid in self.held() if self._stopped_since(sid) <= now - self.settings.sandbox_idle_s]
        for sid in idle:
            self.closer.later(self._batches[sid].release().close)
        return len(idle)

    def _stopped_since(self, sid: str) -> float:
        """When the rig of ``sid`` stopped, if its sandbox may be let go now; +inf if not (it runs, or opens)."""
        batch = self._batches.get(sid)
        if batch is None or not batch.holds_sandbox or batch.pinned or self.scheduler.is_running(self._sessions[sid]):
            return float("inf")
        return batch.idle_since

    def _longest_stopped(self, among: Sequence[str]) -> str | None:
        since, sid = min(((self._stopped_since(s), s) for s in among), default=(float("inf"), None))
        return sid if since < float("inf") else None

    def _make_room(self, session: LiveSession) -> list[sandbox.SandboxedController]:
        """Count a sandbox as ``session``'s from now, letting go of stopped rigs' as the limits need; the
        controllers let go, to close before the launch. No await in here: the count and the claim are one step."""
        s = self.settings
        held = {sid: owner for sid, owner in self.held().items() if sid != session.id}
        freed = []
        mine = [sid for sid, owner in held.items() if owner == session.owner_id]
        if len(mine) >= s.max_sandboxes_per_student:
            sid = self._longest_stopped(mine)
            if sid is None:
                raise LimitReached(f"Your own controllers hold {len(mine)} sandboxes, driving running rigs: the "
                                   f"most one student may. Stop one of those rigs first.", field="code")
            freed.append(self._batches[sid].release())
            del held[sid]
        if len(held) >= s.bench_sandboxes:
            sid = self._longest_stopped(list(held))
            if sid is None:
                short = every_sandbox(s.bench_sandboxes, "for students' own controllers")
                raise SandboxesInUse(f"{short} driving running rigs. Try again in {SANDBOX_RETRY_S:g} s, or use "
                                     f"the built-in controller.")
            freed.append(self._batches[sid].release())
        self._launching[session.id] = session.owner_id
        return freed

    def _sandbox_config(self) -> sandbox.SandboxConfig:
        """The machine's sandbox, on this server's slots (blocking the first time: it may copy numpy)."""
        if self._config is None:
            s, base = self.settings, sandbox.default_config()
            self._config = dataclasses.replace(
                base, slots=s.sandbox_slots, uid_base=s.sandbox_uid_base, slot_wait_s=SLOT_WAIT_S,
                lock_dir=str(s.sandbox_lock_dir) if s.sandbox_lock_dir is not None else base.lock_dir)
        return self._config

    async def launch(self, session: LiveSession, make: Callable[[sandbox.SandboxConfig], T]) -> T:
        """``make(config)`` on a thread once a sandbox may be ``session``'s: :class:`sandbox.SandboxBusy` (503)
        if the machine's slots stay taken after one stopped rig of ours let its own go."""
        freed = self._make_room(session)
        try:
            await asyncio.to_thread(_close_all, freed)
            config = await asyncio.to_thread(self._sandbox_config)
            for attempt in range(2):
                try:
                    await asyncio.to_thread(sandbox.probe, config)
                    return await asyncio.to_thread(make, config)
                except sandbox.SandboxBusy:
                    # The slots are the machine's (grading takes them too): ours are the ones we can free.
                    sid = self._longest_stopped(list(self.held()))
                    if attempt or sid is None:
                        raise
                    await asyncio.to_thread(self._batches[sid].release().close)
            raise AssertionError("unreachable")
        finally:
            self._launching.pop(session.id, None)


def _close_all(controllers: list[sandbox.SandboxedController]) -> None:
    for c in controllers:
        c.close()
