"""Logging in under a class's 9 am storm: bounded password checks and failed-login limits.

A login is three short steps, never one long one:

1. the failed-login limits and the user's stored hash are read (one short
   database session on the logins' own two threads, so logins hold at most
   two of the pool's connections however many arrive);
2. the password is checked on a thread of :class:`HashGate`, at most one
   per core at once; up to ``login_queue_max`` logins wait their turn, one
   more is answered 503 with ``Retry-After`` (the page retries);
3. the login (or the failure) is written in a second short session.

The limits count failures in the database (``login_failures``), so they
hold across workers and restarts; a limit answers 429 with ``Retry-After``
before any hashing, so a flood of wrong passwords costs a database read
each, not an argon2 check.

Two kinds of login (OWASP's device cookies, :mod:`app.devices`): one
presenting a valid device token for its account has a hash gate of its own
(``device_gate``), so it never queues behind anonymous logins, and its
failures count against that token alone (``device:NONCE``), which is locked for the window after
``login_max_failures_per_device``. Every other login is anonymous: its
failures count against the account (``user:NAME``), the client address
(``addr:IP``) and one budget all anonymous logins share (``anon:all``), and
any of those limits refuses it. So a flood locks out the flooded account and
then every new device for a window, never a returning student.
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
from dataclasses import dataclass
from typing import Any, TypeVar, cast

from sqlalchemy import Table, case, delete, select
from sqlalchemy.dialects.postgresql import insert as pg_insert
from sqlalchemy.dialects.sqlite import insert as sqlite_insert
from sqlalchemy.orm import Session

from . import devices, security
from .db import Database
from .errors import NotAuthenticated, ServerBusy, TooManyRequests
from .models import LoginFailures, User
from .settings import Settings

T = TypeVar("T")

BAD_LOGIN = "Wrong username or password."
# Password checks run this much nicer than the rest of the server (argon2's lane threads inherit it),
# so on a busy machine the event loop answering logged-in students gets the CPU first.
HASH_NICENESS = 10
# A known device's check is a returning student's: it outranks the flood's anonymous checks, still below the loop.
DEVICE_HASH_NICENESS = 5
# Two threads for the logins' database steps: each takes a millisecond, and two keep
# a storm of logins from holding more than two of the pool's connections.
_DB_THREADS = 2
#: The one key of the budget every anonymous login's failures share.
ANONYMOUS_BUDGET = "anon:all"


@dataclass(frozen=True)
class Login:
    """A login made: the user, its token, its CSRF token (cookies only) and the device's token."""

    user: User
    token: str
    csrf: str | None
    device_token: str


class HashGate:
    """At most ``slots`` password checks at once; at most ``queue_max`` waiting, and ``max_wait_s`` of them."""

    def __init__(self, slots: int, queue_max: int, max_wait_s: float, name: str, niceness: int = HASH_NICENESS):
        self.slots = slots
        self.queue_max = queue_max
        self.max_wait_s = max_wait_s
        self.waiting = 0
        self.running = 0
        self.mean_s = 0.15  # a first guess; learnt from the checks made
        self._started: dict[int, float] = {}  # the checks running, by id: when each began
        self._semaphore = asyncio.Semaphore(slots)
        self._threads = ThreadPoolExecutor(max_workers=slots, thread_name_prefix=f"dynolab-argon2-{name}",
                                           initializer=_be_nice, initargs=(niceness,))

    def retry_after_s(self) -> float:
        """How long the queue takes to drain at the current rate.

        A check running longer than the mean so far says more about the rate
        now (a machine just loaded by a flood) than the mean does.
        """
        now = time.perf_counter()
        per_check = max([self.mean_s, *(now - t for t in self._started.values())])
        return (self.waiting + self.running + 1) * per_check / self.slots

    def refuse_if_full(self) -> None:
        """503 with ``Retry-After`` if a newcomer would not get a slot within ``max_wait_s``.

        Bounded by time as well as count: a login let in is checked within a
        stated wait, not after minutes in a queue a flood has filled.
        """
        if self._semaphore.locked() and (self.waiting >= self.queue_max
                                         or self.retry_after_s() > self.max_wait_s):
            raise ServerBusy("Many people are logging in right now; try again in a moment.",
                             retry_after_s=self.retry_after_s())

    @contextlib.asynccontextmanager
    async def slot(self) -> AsyncIterator[None]:
        """Hold one of the slots (waiting in the queue for it), or 503 if the queue is full."""
        self.refuse_if_full()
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
        marker = object()
        self._started[id(marker)] = start
        try:
            return await asyncio.get_running_loop().run_in_executor(self._threads, fn, *args)
        finally:
            del self._started[id(marker)]
            self.mean_s = 0.7 * self.mean_s + 0.3 * (time.perf_counter() - start)

    def close(self) -> None:
        self._threads.shutdown(wait=False, cancel_futures=True)


def _be_nice(increment: int) -> None:
    # Linux: niceness is per thread (a tid is a pid here) and threads started from this one inherit it.
    # Relative to the server's own: under `nice` an absolute value could put checks above the event loop.
    with contextlib.suppress(OSError, AttributeError):
        tid = threading.get_native_id()
        os.setpriority(os.PRIO_PROCESS, tid, min(19, os.getpriority(os.PRIO_PROCESS, tid) + increment))


class FailureLimits:
    """Failed logins per key (``user:NAME``, ``addr:IP``, ``device:NONCE``, ``anon:all``) in fixed windows.

    A key found limited is also remembered here until its window ends (at
    most ``remember`` keys, oldest dropped first), so a flood's every next
    attempt is refused without a database read; the database stays the truth
    that all workers share.
    """

    def __init__(self, window_s: float, limits: dict[str, int], remember: int = 10_000):
        self.window_s = window_s
        self.limits = limits  # by the key's kind: "user", "addr", "device", "anon"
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
        return self.limits[key.split(":", 1)[0]]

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
        queue = (settings.hash_concurrency, settings.login_queue_max, settings.login_queue_max_wait_s)
        self.gate = HashGate(*queue, "anonymous")
        # Known devices have checks (and a database thread) of their own: a flood filling the anonymous
        # queue never stands between a returning student and their check. At most twice the checks at
        # once, then, and only while a flood and a class's own logins coincide.
        self.device_gate = HashGate(*queue, "device", DEVICE_HASH_NICENESS)
        self.limits = FailureLimits(settings.login_window_s, {
            "user": settings.login_max_failures_per_account, "addr": settings.login_max_failures_per_address,
            "device": settings.login_max_failures_per_device, "anon": settings.login_max_anonymous_failures})
        self._db_threads = ThreadPoolExecutor(max_workers=_DB_THREADS, thread_name_prefix="dynolab-login-db")
        self._device_db_thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="dynolab-login-db-device")

    async def _in_db(self, fn: Callable[[Session], T], device: bool = False) -> T:
        def step() -> T:
            with self.db.session() as s:
                return fn(s)
        threads = self._device_db_thread if device else self._db_threads
        return await asyncio.get_running_loop().run_in_executor(threads, step)

    async def log_in(self, username: str, password: str, address: str | None, kind: str,
                     device_token: str | None = None) -> Login:
        """Check the password; return the user, a new login token, its CSRF token and a device token."""
        account = f"user:{username[:64]}"
        anonymous = [account, f"addr:{address or 'unknown'}", ANONYMOUS_BUDGET]
        secret = self.settings.secret
        device = devices.verify(secret, username, device_token, time.time())

        def look_up(s: Session) -> tuple[float, float, User | None]:
            now = time.time()
            device_wait = self.limits.wait_s(s, [device.key], now) if device else 0.0
            return device_wait, self.limits.wait_s(s, anonymous, now), security.find_user(s, username)

        def limited(wait: float) -> TooManyRequests:
            return TooManyRequests(f"Too many failed logins; try again in {max(1, round(wait))} s.",
                                   retry_after_s=wait)

        # A device locked by its own failures logs in as anyone would.
        if device and self.limits.known_wait_s([device.key], time.time()) > 0:
            device = None
        if device is None:
            if (wait := self.limits.known_wait_s(anonymous, time.time())) > 0:
                raise limited(wait)
            self.gate.refuse_if_full()  # before the database read: a flood's 503s cost none
        device_wait, anonymous_wait, user = await self._in_db(look_up, device is not None)
        if device_wait > 0:
            device = None
        if device is None and anonymous_wait > 0:
            raise limited(anonymous_wait)
        keys = [device.key] if device else anonymous
        gate = self.device_gate if device else self.gate
        async with gate.slot():
            # Asked again once a slot is ours: failures counted while this login queued (a flood's,
            # or this device's own) may have reached the limit, and then it costs no password check.
            wait = await self._in_db(lambda s: self.limits.wait_s(s, keys, time.time()), device is not None)
            if wait > 0:
                raise limited(wait)
            ok = await gate.check(security.verify_password, password, user.password_hash if user else None)
        if not ok or user is None:
            await self._in_db(lambda s: self.limits.fail(s, keys, time.time()), device is not None)
            raise NotAuthenticated(BAD_LOGIN, code="bad_credentials")
        # A known device keeps its nonce (and so its failures) with a new expiry; a new one gets its own.
        device_out = devices.issue(secret, user.username, self.settings.login_device_ttl_s, time.time(),
                                   device.nonce if device else None)

        def store(s: Session) -> tuple[str, str | None]:
            issued = security.issue_token(s, user, kind, secret, self.settings.token_ttl_s)
            if device is None:
                self.limits.clear(s, account)
            return issued

        token, csrf = await self._in_db(store, device is not None)
        return Login(user, token, csrf, device_out)

    def close(self) -> None:
        self.gate.close()
        self.device_gate.close()
        self._db_threads.shutdown(wait=False, cancel_futures=True)
        self._device_db_thread.shutdown(wait=False, cancel_futures=True)
