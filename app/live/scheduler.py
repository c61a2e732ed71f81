"""One scheduler steps every running rig in real time: no thread per session.

Running sessions are grouped by (rig, sample period); each group is one
batch of the engine, advanced by one compiled call per tick by as many
periods as real time has moved on since the group began. The compiled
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
from dataclasses import dataclass, field

import numpy as np

from .engines import Engine
from .session import LiveSession

log = logging.getLogger(__name__)

#: A group that falls further behind real time than this gives the time up
#: (the real-time factor drops) instead of bursting to catch up.
MAX_CATCH_UP_S = 1.0


class Group:
    """The running sessions of one (rig, sample period): one batch, one clock."""

    def __init__(self, engine: Engine, dt: float):
        self.engine = engine
        self.dt = dt
        self.members: list[LiveSession] = []
        self.batch = None
        # Step k is due at epoch + k·dt: stepped by the monotonic clock, reported in wall-clock time.
        self.epoch_mono_s = time.monotonic()
        self.epoch_s = time.time()
        self.steps = 0
        self.dropped_s = 0.0

    def join(self, session: LiveSession) -> None:
        assert session.batch is not None and session.group is None
        self.batch = session.batch if self.batch is None else self.engine.stack([self.batch, session.batch])
        self.members.append(session)
        session.batch = None
        session.group = self

    def leave(self, session: LiveSession) -> None:
        i = self.members.index(session)
        session.batch = self.engine.take(self.batch, [i])
        rest = [j for j in range(len(self.members)) if j != i]
        self.batch = self.engine.take(self.batch, rest) if rest else None
        self.members.pop(i)
        session.group = None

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


@dataclass
class SchedulerStats:
    ticks: int = 0
    late_ticks: int = 0
    step_s: float = 0.0
    max_step_s: float = 0.0
    samples: int = 0
    started_s: float = field(default_factory=time.time)


def _place(session: LiveSession):
    """The batch holding the session's state and its row there."""
    if session.group is not None:
        return session.group.batch, session.group.members.index(session)
    return session.batch, 0


class Scheduler:
    """Ticks every ``tick_s``; ``on_tick`` hands the results back to the manager."""

    def __init__(self, tick_s: float, on_tick: Callable[[list[StepResult]], Awaitable[None]],
                 every_second: Callable[[], Awaitable[None]]):
        self.tick_s = tick_s
        self.groups: dict[tuple[str, float], Group] = {}
        self.lock = asyncio.Lock()
        self.stats = SchedulerStats()
        self._on_tick = on_tick
        self._every_second = every_second
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="dynolab-engine")
        self._task: asyncio.Task | None = None

    # Placement; callers hold ``lock``.

    def join(self, session: LiveSession) -> None:
        key = (session.rig, session.sample_period_s)
        group = self.groups.get(key)
        if group is None:
            group = self.groups[key] = Group(session.engine, session.sample_period_s)
        group.join(session)

    def leave(self, session: LiveSession) -> None:
        group = session.group
        if group is None:
            return
        group.leave(session)
        if not group.members:
            self.groups.pop((session.rig, group.dt), None)

    def configure(self, session: LiveSession, config) -> None:
        batch, i = _place(session)
        batch.configure(i, config)

    def reset(self, session: LiveSession) -> None:
        batch, i = _place(session)
        batch.reset(i)

    @property
    def running(self) -> int:
        return sum(len(g.members) for g in self.groups.values())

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
    """On the engine thread: step each group, write every member's new rows to its recording."""
    results = []
    for group, n in plan:
        first = group.steps
        out = group.batch.advance(n)
        group.steps += n
        finite = np.isfinite(out).all(axis=2)
        broken = ~finite.all(axis=1)
        bad = (broken | group.batch.faulted()).tolist()
        rows = []
        for i, session in enumerate(group.members):
            mine = out[i]
            if broken[i]:
                # Keep what came before the first non-finite sample; the manager stops the session.
                mine = mine[: int(np.argmin(finite[i]))]
            try:
                session.recording.append(mine)  # one file per session: this loop is its writes
            except OSError:  # a full disk: nothing of this tick was kept; the manager stops the rigs
                mine = mine[:0]
            rows.append(mine)
        results.append(StepResult(group, first, rows, bad))
    return results
