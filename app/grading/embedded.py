"""The embedded queue: worker processes the server starts, each polling the submissions table.

Grading runs numpy and the compiled rig kernels for tens of milliseconds to
seconds; in the server's process it would stall every stream. So the server
starts ``grading_workers`` processes (spawned, not forked: the server has
threads) that claim rows with a lease (:mod:`.jobs`); a process that dies is
replaced, and its row is re-run once its lease passes.
"""

from __future__ import annotations

import asyncio
import logging
import multiprocessing
import os
import signal
import time
from multiprocessing.process import BaseProcess

from ..db import Database
from .jobs import grade_next

log = logging.getLogger(__name__)


def warm_up() -> None:
    """Load the compiled kernels before the first job, not during a student's grade."""
    import numpy as np

    from sim.rigs import RIGS

    for kind in RIGS.values():
        kind.batch([kind.config(kind.settings.defaults())], np.random.default_rng(0)).advance(2)


def run_worker(database_url: str, name: str, lease_s: float, poll_s: float, parent_pid: int | None,
               key: bytes) -> None:
    """A worker's loop: grade the oldest due submission, or wait ``poll_s``; ends with its parent or SIGTERM."""
    stopping = False

    def stop(*_: object) -> None:
        nonlocal stopping
        stopping = True

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    db = Database(database_url)
    warm_up()
    try:
        while not stopping:
            if parent_pid is not None and os.getppid() != parent_pid:
                break  # the server died: its replacement starts its own workers
            try:
                busy = grade_next(db, name, lease_s, key=key)
            except Exception:  # the database went away for a moment: the row is still the truth
                log.exception("grading worker %s: a job failed outside the grader", name)
                busy = False
            if not busy:
                time.sleep(poll_s)
    finally:
        db.dispose()


class WorkerPool:
    """``n`` grading processes, kept at ``n`` while the server runs."""

    def __init__(self, database_url: str, n: int, lease_s: float, poll_s: float, key: bytes):
        self.database_url, self.n, self.lease_s, self.poll_s = database_url, n, lease_s, poll_s
        self.key = key  # handed over the spawn pipe, not the command line: `ps` shows no key
        self._ctx = multiprocessing.get_context("spawn")
        self.processes: list[BaseProcess] = []
        self._watch: asyncio.Task | None = None
        self._started = 0

    def _spawn(self) -> BaseProcess:
        self._started += 1
        name = f"embedded-{os.getpid()}-{self._started}"
        proc = self._ctx.Process(target=run_worker, name=name, daemon=True,
                                 args=(self.database_url, name, self.lease_s, self.poll_s, os.getpid(), self.key))
        proc.start()
        return proc

    @property
    def pids(self) -> list[int]:
        return [p.pid for p in self.processes if p.pid is not None and p.is_alive()]

    async def start(self) -> None:
        self.processes = [await asyncio.to_thread(self._spawn) for _ in range(self.n)]
        if self.n:
            self._watch = asyncio.create_task(self._keep_up())

    async def _keep_up(self) -> None:
        while True:
            await asyncio.sleep(1.0)
            for i, proc in enumerate(self.processes):
                if not proc.is_alive():
                    log.warning("grading worker %s ended (exit %s); starting another", proc.name, proc.exitcode)
                    self.processes[i] = await asyncio.to_thread(self._spawn)

    async def stop(self) -> None:
        if self._watch is not None:
            self._watch.cancel()
            try:
                await self._watch
            except asyncio.CancelledError:
                pass
        await asyncio.to_thread(self._stop_all)

    def _stop_all(self) -> None:
        for proc in self.processes:
            if proc.is_alive():
                proc.terminate()
        deadline = time.monotonic() + 10
        for proc in self.processes:
            proc.join(max(0.1, deadline - time.monotonic()))
            if proc.is_alive():
                proc.kill()
                proc.join(2)
