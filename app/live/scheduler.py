"""One scheduler steps every running rig in real time: no thread per session.

Running sessions are grouped by (rig, sample period, memory class); each group is one
batch of the engine, advanced by one compiled call per tick by as many
periods as real time has moved on since the group began. A session whose
backend asks for it (a board, the student's code) is a group of its own,
never joined with another; a board's ``advance`` hands back the samples it
measured since the last call (as many as the board's clock made, not
necessarily the periods asked for). The compiled
kernels release the GIL, so the stepping and the recording writes run on a
worker thread while the event loop goes on sending frames.
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from collections.abc import Awaitable, Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim.batch import RigBatch

from .session import LiveSession

log = logging.getLogger(__name__)

#: A group that falls further behind real time than this gives the time up
#: (the real-time factor drops) instead of bursting to catch up.
MAX_CATCH_UP_S = 1.0


class Group:
    """The running sessions of one (rig, sample period, memory class): one batch, one clock."""

    def __init__(self, dt: float, measured: bool = False):
        self.dt = dt
        #: A hardware rig's group: its rows are what the board measured, due when they arrive.
        self.measured = measured
        self.members: list[LiveSession] = []
        self.batch: RigBatch | None = None
        # Step k is due at epoch + k·dt: stepped by the monotonic clock, reported in wall-clock time.
        self.epoch_mono_s = time.monotonic()
        self.epoch_s = time.time()
        self.steps = 0
        self.dropped_s = 0.0

    def join(self, session: LiveSession, row: RigBatch) -> None:
        self.batch = row if self.batch is None else self.batch.joined([row])
        self.members.append(session)

    def leave(self, session: LiveSession) -> RigBatch:
        """Take ``session`` out; its one-row batch, state carried over."""
        assert self.batch is not None
        i = self.members.index(session)
        row = self.batch.take([i])
        rest = [j for j in range(len(self.members)) if j != i]
        self.batch = self.batch.take(rest) if rest else None
        self.members.pop(i)
        return row

    def due(self, now_mono_s: float) -> int:
        """Periods to step now to be level with real time."""
        behind = math.floor((now_mono_s - self.epoch_mono_s) / self.dt + 1e-9) - self.steps
        cap = max(1, int(MAX_CATCH_UP_S / self.dt))
        if behind > cap:
            given_up = (behind - cap) * self.dt
            self.dropped_s += given_up
            self.epoch_mono_s += given_up
            self.epoch_s += given_up
            behind = cap
        return max(0, behind)


@dataclass
class StepResult:
    group: Group
    first_step: int
    rows: list[np.ndarray]
    bad: list[bool]
    #: Wall-clock (Unix) time the step came back: when a measured group's newest sample was due.
    wall_s: float = 0.0

    def last_due_s(self, n_rows: int) -> float:
        """When the newest of ``n_rows`` rows was due in real time."""
        if self.group.measured:
            return self.wall_s
        return self.group.epoch_s + (self.first_step + n_rows - 1) * self.group.dt


@dataclass
class SchedulerStats:
    ticks: int = 0
    late_ticks: int = 0
    step_s: float = 0.0
    max_step_s: float = 0.0


#: (rig, sample period, long memory) for simulated rows; (rig, sample period, "<tag>:<session>") for a
#: session whose backend steps alone ("hw": a board, "code": a rig driven by a student's code).
GroupKey = tuple[str, float, bool | str]


class Scheduler:
    """Ticks every ``tick_s``; ``on_tick`` hands the results back to the runner.

    The scheduler owns where each session's rig is: a one-row batch of its
    own while stopped (*parked*), a row of its group's batch while running.
    Sessions carry no placement; callers hold ``lock`` to change it.
    """

    def __init__(self, tick_s: float, on_tick: Callable[[list[StepResult]], Awaitable[None]],
                 every_second: Callable[[], Awaitable[None]], long_memory_samples: int = 1 << 14):
        self.tick_s = tick_s
        self.groups: dict[GroupKey, Group] = {}
        self.lock = asyncio.Lock()
        self.stats = SchedulerStats()
        #: Rows whose controller remembers more than this many samples get groups of their own, so
        #: one long repetitive-control memory is not carried by every row of a big group.
        self.long_memory_samples = long_memory_samples
        self._parked: dict[str, RigBatch] = {}
        self._running: dict[str, GroupKey] = {}
        self._on_tick = on_tick
        self._every_second = every_second
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="dynolab-engine")
        self._task: asyncio.Task | None = None

    # Placement; callers hold ``lock``.

    def has(self, session: LiveSession) -> bool:
        return session.id in self._parked or session.id in self._running

    def is_running(self, session: LiveSession) -> bool:
        return session.id in self._running

    def park(self, session: LiveSession, batch: RigBatch) -> None:
        """A new (or restored) session's rig, at rest, in a one-row batch."""
        assert batch.n_sessions == 1 and not self.has(session)
        self._parked[session.id] = batch

    def key_of(self, session: LiveSession) -> GroupKey:
        tag = session.backend.group_tag
        if tag is not None:
            return (session.rig, session.sample_period_s, f"{tag}:{session.id}")
        long = session.kind.memory_samples(session.config) > self.long_memory_samples
        return (session.rig, session.sample_period_s, long)

    def join(self, session: LiveSession) -> None:
        """Start stepping a parked session with the others of its kind."""
        row = self._parked.pop(session.id)
        key = self.key_of(session)
        group = self.groups.get(key)
        if group is None:
            group = self.groups[key] = Group(session.sample_period_s, measured=session.backend.measured)
        group.join(session, row)
        self._running[session.id] = key

    def leave(self, session: LiveSession) -> None:
        """Stop stepping a running session; its state stays, parked."""
        key = self._running.pop(session.id, None)
        if key is None:
            return
        group = self.groups[key]
        self._parked[session.id] = group.leave(session)
        if not group.members:
            del self.groups[key]

    def drop(self, session: LiveSession) -> RigBatch | None:
        """Forget a session's rig (deleted, or a board let go); the batch it had, if any."""
        self.leave(session)
        return self._parked.pop(session.id, None)

    def configure(self, session: LiveSession, config: Any) -> None:
        """The session's rig takes ``config`` now (the session's setup must already say so)."""
        running = self.is_running(session)
        moves = running and self.key_of(session) != self._running[session.id]
        if moves:
            self.leave(session)
        batch, i = self._place(session)
        batch.configure(i, config)
        if moves:
            self.join(session)

    def reset(self, session: LiveSession) -> None:
        batch, i = self._place(session)
        batch.reset(i)

    def batch_of(self, session: LiveSession) -> RigBatch:
        """The batch holding the session's rig (for a board: the board itself)."""
        return self._place(session)[0]

    def _place(self, session: LiveSession) -> tuple[RigBatch, int]:
        key = self._running.get(session.id)
        if key is None:
            return self._parked[session.id], 0
        group = self.groups[key]
        assert group.batch is not None
        return group.batch, group.members.index(session)

    @property
    def running(self) -> int:
        return len(self._running)

    # The loop.

    def start(self) -> None:
        self._task = asyncio.create_task(self._run(), name="dynolab-scheduler")

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
            try:
                await self._task
            except asyncio.CancelledError:
                pass
            self._task = None
        self._executor.shutdown(wait=True)

    async def run_in_engine(self, fn, *args):
        """Run ``fn`` on the engine thread (serialised with the stepping)."""
        return await asyncio.get_running_loop().run_in_executor(self._executor, fn, *args)

    async def _run(self) -> None:
        loop = asyncio.get_running_loop()
        next_at = loop.time()
        next_second = next_at + 1.0
        while True:
            next_at += self.tick_s
            delay = next_at - loop.time()
            if delay > 0:
                await asyncio.sleep(delay)
            else:
                self.stats.late_ticks += 1
                if delay < -1.0:
                    next_at = loop.time()
            try:
                await self.tick()
                if loop.time() >= next_second:
                    next_second = loop.time() + 1.0
                    await self._every_second()
            except asyncio.CancelledError:
                raise
            except Exception:
                log.exception("scheduler tick failed")

    async def tick(self) -> None:
        async with self.lock:
            now = time.monotonic()
            plan = [(g, g.due(now)) for g in self.groups.values()]
            plan = [(g, n) for g, n in plan if n > 0 and g.members]
            if not plan:
                return
            started = time.perf_counter()
            results = await self.run_in_engine(_advance, plan)
            spent = time.perf_counter() - started
            self.stats.ticks += 1
            self.stats.step_s += spent
            self.stats.max_step_s = max(self.stats.max_step_s, spent)
            await self._on_tick(results)


def _advance(plan: list[tuple[Group, int]]) -> list[StepResult]:
    """On the engine thread: step each group, write the new rows of every member recording to its file."""
    results = []
    for group, n in plan:
        first = group.steps
        assert group.batch is not None  # planned groups have members
        out = group.batch.advance(n)
        group.steps += n
        # A board's rows are measurements: the columns it cannot measure (the model's θ, ω) are NaN by
        # design, and its faults come through faulted(), not through the numbers.
        finite: np.ndarray = np.ones(out.shape[:2], dtype=bool) if group.measured else np.isfinite(out).all(axis=2)
        broken = ~np.asarray(finite.all(axis=1))
        bad = (broken | group.batch.faulted()).tolist()
        rows = []
        for i, session in enumerate(group.members):
            mine = out[i]
            if broken[i]:
                # Keep what came before the first non-finite sample; the manager stops the session.
                mine = mine[: int(np.argmin(finite[i]))]
            if session.recording_on:
                try:
                    # One file per session: this loop is its writes. session.samples is this tick's first index.
                    session.recording.append(mine[:, session.recorded_index], session.samples)
                except OSError:  # a full disk: nothing of this tick was kept; the manager stops the rigs
                    mine = mine[:0]
            rows.append(mine)
        results.append(StepResult(group, first, rows, bad, time.time()))
    return results
