"""A storm of students logging in at once (issue 9, item 1), on SQLite and PostgreSQL.

Before: 162 of 200 answered 500 (the pool exhausted, "database is locked" on
INSERT INTO auth_tokens) and a logged-in student's ``GET /auth/me`` took up to
94 s, because each login held its database session through the argon2 check.
Now none is a 500: each is a 200, or a 503 with ``Retry-After`` that a retry
turns into a 200, and the logged-in student keeps being answered.
"""

from __future__ import annotations

import asyncio
import time

import httpx

# Every login is a real argon2 check (~0.1 s of both cores each, one at a time). The failures were a pool of
# 10 + 20 connections held through the check and SQLite's writer lock: 60 at once overrun both, in 6 s of an
# idle 2-core machine instead of 20. The class-sized storm (200, and the watcher's p99) is measured by
# benchmarks/class_storm.py.
#: The storm's point is what real password checks cost: the server's own argon2 parameters (tests/conftest.py).
REAL_PASSWORD_HASH = True
STORM = {"sqlite": 60, "postgres": 50}


async def _log_in(c: httpx.AsyncClient, name: str, password: str) -> list[httpx.Response]:
    """The page's behaviour: on 503, wait Retry-After and try again (bounded)."""
    answers = []
    for _ in range(20):
        r = await c.post("/auth/login", json={"username": name, "password": password})
        answers.append(r)
        if r.status_code != 503:
            break
        await asyncio.sleep(float(r.headers["Retry-After"]))
    return answers


async def _storm(live, names: list[str], watcher: dict[str, str]) -> tuple[list[list[httpx.Response]], list[float]]:
    limits = httpx.Limits(max_connections=len(names) + 1, max_keepalive_connections=len(names) + 1)
    async with httpx.AsyncClient(base_url=live.api, timeout=120.0, limits=limits) as c:
        done = asyncio.Event()
        latencies: list[float] = []

        async def watch() -> None:
            while not done.is_set():
                start = time.perf_counter()
                r = await c.get("/auth/me", headers=watcher)
                assert r.status_code == 200, r.text
                latencies.append(time.perf_counter() - start)
                await asyncio.sleep(0.05)

        watching = asyncio.create_task(watch())
        try:
            results = await asyncio.gather(*(_log_in(c, n, live.password) for n in names))
        finally:
            done.set()
            await watching
        return results, latencies


def test_a_storm_of_simultaneous_logins_gets_no_500(live_server, add_users_fast):
    storm = STORM["postgres" if live_server.settings.database_url.startswith("postgresql") else "sqlite"]
    names = add_users_fast(live_server, "storm", storm)
    watcher = live_server.bearer(names[0])
    results, latencies = asyncio.run(_storm(live_server, names, watcher))
    every = [r for answers in results for r in answers]
    assert not [r for r in every if r.status_code >= 500 and r.status_code != 503], \
        {r.status_code for r in every}
    assert all(r.headers.get("Retry-After", "").isdigit() for r in every if r.status_code == 503)
    assert [answers[-1].status_code for answers in results] == [200] * storm
    assert all(answers[-1].json()["csrf_token"] for answers in results)
    # The logged-in student was answered all along (before: up to 94 s); the p99 is the benchmark's.
    assert latencies and max(latencies) < 5.0, max(latencies)
