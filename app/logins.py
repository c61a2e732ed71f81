"""Logging in under a class's 9 am storm: bounded password checks and failed-login limits.

A login is three short steps, never one long one:

1. the failed-login limits and the user's stored hash are read (one short
   database session on the logins' own two threads, so logins hold at most
   two of the pool's connections however many arrive);
2. the password is checked on a thread of :class:`HashGate`, at most one
   per core at once; up to ``login_queue_max`` logins wait their turn, one
   more is answered 503 with ``Retry-After`` (the page retries);
3. the login (or the failure) is written in a second short session.

The limits count failures per account and per client address in the
database (``login_failures``), so they hold across workers and restarts; a
limit answers 429 with ``Retry-After`` before any hashing, so a flood of
wrong passwords costs a database read each, not an argon2 check.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import threading
import time
from collections import OrderedDict
from collections.abc import AsyncIterator, Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any, TypeVar, cast

from sqlalchemy import Table, case, delete, select
from sqlalchemy.dialects.postgresql import insert as pg_insert
from sqlalchemy.dialects.sqlite import insert as sqlite_insert
from sqlalchemy.orm import Session

from . import security
from .db import Database
from .errors import NotAuthenticated, ServerBusy, TooManyRequests
from .models import LoginFailures, User
from .settings import Settings

T = TypeVar("T")

BAD_LOGIN = "Wrong username or password."
# Password checks run this much nicer than the rest of the server (argon2's lane threads inherit it),
# so on a busy machine the event loop answering logged-in students gets the CPU first.
HASH_NICENESS = 10
# Two threads for the logins' database steps: each takes a millisecond, and two keep
# a storm of logins from holding more than two of the pool's connections.
_DB_THREADS = 2


class HashGate:
    """At most ``slots`` password checks at once, at most ``queue_max`` waiting for one."""

    def __init__(self, slots: int, queue_max: int):
        self.slots = slots
        self.queue_max = queue_max
        self.waiting = 0
        self.running = 0
        self.mean_s = 0.15  # a first guess; learnt from the checks made
        self._semaphore = asyncio.Semaphore(slots)
        self._threads = ThreadPoolExecutor(max_workers=slots, thread_name_prefix="dynolab-argon2",
                                           initializer=_be_nice)

    def retry_after_s(self) -> float:
        """How long the queue takes to drain at the current rate."""
        return (self.waiting + self.running + 1) * self.mean_s / self.slots

    @contextlib.asynccontextmanager
    async def slot(self) -> AsyncIterator[None]:
        """Hold one of the slots (waiting in the queue for it), or 503 if the queue is full."""
        if self._semaphore.locked() and self.waiting >= self.queue_max:
            raise ServerBusy("Many people are logging in right now; try again in a moment.",
                             retry_after_s=self.retry_after_s())
        self.waiting += 1
        try:
            await self._semaphore.acquire()
        finally:
            self.waiting -= 1
        self.running += 1
        try:
            yield
        finally:
            self.running -= 1
            self._semaphore.release()

    async def check(self, fn: Callable[..., T], *args: Any) -> T:
        """Run the password check ``fn`` on the gate's threads (call it holding a :meth:`slot`)."""
        start = time.perf_counter()
        try:
            return await asyncio.get_running_loop().run_in_executor(self._threads, fn, *args)
        finally:
            self.mean_s = 0.9 * self.mean_s + 0.1 * (time.perf_counter() - start)

    def close(self) -> None:
        self._threads.shutdown(wait=False, cancel_futures=True)


def _be_nice() -> None:
    # Linux: niceness is per thread (a tid is a pid here) and threads started from this one inherit it.
    with contextlib.suppress(OSError, AttributeError):
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), HASH_NICENESS)


class FailureLimits:
    """Failed logins per key (``user:NAME``, ``addr:IP``) in fixed windows, in the database.

    A key found limited is also remembered here until its window ends (at
    most ``remember`` keys, oldest dropped first), so a flood's every next
    attempt is refused without a database read; the database stays the truth
    that all workers share.
    """

    def __init__(self, window_s: float, per_account: int, per_address: int, remember: int = 10_000):
        self.window_s = window_s
        self.per_account = per_account
        self.per_address = per_address
        self.remember = remember
        self._until: OrderedDict[str, float] = OrderedDict()

    def known_wait_s(self, keys: list[str], now: float) -> float:
        """Seconds left on a limit this worker has already seen (0: ask the database)."""
        wait = 0.0
        for key in keys:
            until = self._until.get(key)
            if until is not None:
                if until > now:
                    wait = max(wait, until - now)
                else:
                    del self._until[key]
        return wait

    def _remember(self, key: str, until: float) -> None:
        self._until[key] = until
        self._until.move_to_end(key)
        while len(self._until) > self.remember:
            self._until.popitem(last=False)

    def _limit(self, key: str) -> int:
        return self.per_account if key.startswith("user:") else self.per_address

    def wait_s(self, db: Session, keys: list[str], now: float) -> float:
        """Seconds until every key may try again (0: now)."""
        rows = db.scalars(select(LoginFailures).where(LoginFailures.key.in_(keys),
                                                      LoginFailures.window_start_s > now - self.window_s))
        wait = 0.0
        for row in rows:
            if row.failures >= self._limit(row.key):
                until = row.window_start_s + self.window_s
                self._remember(row.key, until)
                wait = max(wait, until - now)
        return wait

    def fail(self, db: Session, keys: list[str], now: float) -> None:
        """Count one failure against each key (one upsert each: concurrent failures all count)."""
        insert = pg_insert if db.get_bind().dialect.name == "postgresql" else sqlite_insert
        table = cast(Table, LoginFailures.__table__)
        expired = table.c.window_start_s <= now - self.window_s
        for key in keys:
            stmt = insert(table).values(key=key, window_start_s=now, failures=1)
            stmt = stmt.on_conflict_do_update(index_elements=[table.c.key], set_={
                "failures": case((expired, 1), else_=table.c.failures + 1),
                "window_start_s": case((expired, now), else_=table.c.window_start_s)})
            db.execute(stmt)
        # Windows that have passed hold nothing: the table is as big as the keys failing now.
        db.execute(delete(LoginFailures).where(LoginFailures.window_start_s <= now - self.window_s))

    def clear(self, db: Session, key: str) -> None:
        db.execute(delete(LoginFailures).where(LoginFailures.key == key))
        self._until.pop(key, None)


class Logins:
    """The login flow of one app (``app.state.logins``)."""

    def __init__(self, settings: Settings, db: Database):
        self.settings = settings
        self.db = db
        self.gate = HashGate(settings.hash_concurrency, settings.login_queue_max)
        self.limits = FailureLimits(settings.login_window_s, settings.login_max_failures_per_account,
                                    settings.login_max_failures_per_address)
        self._db_threads = ThreadPoolExecutor(max_workers=_DB_THREADS, thread_name_prefix="dynolab-login-db")

    async def _in_db(self, fn: Callable[[Session], T]) -> T:
        def step() -> T:
            with self.db.session() as s:
                return fn(s)
        return await asyncio.get_running_loop().run_in_executor(self._db_threads, step)

    async def log_in(self, username: str, password: str, address: str | None,
                     kind: str) -> tuple[User, str, str | None]:
        """Check the password; return the user, a new login token and (cookies) its CSRF token."""
        account = f"user:{username[:64]}"
        keys = [account, f"addr:{address or 'unknown'}"]

        def look_up(s: Session) -> tuple[float, User | None]:
            return self.limits.wait_s(s, keys, time.time()), security.find_user(s, username)

        def limited(wait: float) -> TooManyRequests:
            return TooManyRequests(f"Too many failed logins; try again in {max(1, round(wait))} s.",
                                   retry_after_s=wait)

        wait = self.limits.known_wait_s(keys, time.time())
        if wait > 0:
            raise limited(wait)
        wait, user = await self._in_db(look_up)
        if wait > 0:
            raise limited(wait)
        async with self.gate.slot():
            # Asked again once a slot is ours: failures counted while this login queued (a flood's)
            # may have reached the limit, and then it costs no password check.
            wait = await self._in_db(lambda s: self.limits.wait_s(s, keys, time.time()))
            if wait > 0:
                raise limited(wait)
            ok = await self.gate.check(security.verify_password, password, user.password_hash if user else None)
        if not ok or user is None:
            await self._in_db(lambda s: self.limits.fail(s, keys, time.time()))
            raise NotAuthenticated(BAD_LOGIN, code="bad_credentials")
        secret = self.settings.secret

        def store(s: Session) -> tuple[str, str | None]:
            issued = security.issue_token(s, user, kind, secret, self.settings.token_ttl_s)
            self.limits.clear(s, account)
            return issued

        token, csrf = await self._in_db(store)
        return user, token, csrf

    def close(self) -> None:
        self.gate.close()
        self._db_threads.shutdown(wait=False, cancel_futures=True)
