"""Past the login queue the server answers 503 with Retry-After, and a retry after it succeeds."""

from __future__ import annotations

import asyncio

import httpx

#: The queue fills only while real checks take their time: the server's own argon2 parameters.
REAL_PASSWORD_HASH = True
SERVER_SETTINGS = {"login_hash_concurrency": 1, "login_queue_max": 3}


async def _at_once(live, names: list[str]) -> list[httpx.Response]:
    async with httpx.AsyncClient(base_url=live.api, timeout=60.0,
                                 limits=httpx.Limits(max_connections=len(names))) as c:
        return await asyncio.gather(*(c.post("/auth/login", json={"username": n, "password": live.password})
                                      for n in names))


def test_logins_past_the_queue_get_503_with_retry_after(sqlite_server, add_users_fast):
    names = add_users_fast(sqlite_server, "queue", 20)
    first = asyncio.run(_at_once(sqlite_server, names))
    codes = sorted(r.status_code for r in first)
    # One checking and three waiting get through; the rest are told when to come back.
    assert codes.count(200) >= 4 and codes.count(503) >= 1 and set(codes) <= {200, 503}, codes
    busy = [r for r in first if r.status_code == 503]
    for r in busy:
        assert r.json()["error"]["code"] == "busy"
        assert 1 <= int(r.headers["Retry-After"]) <= 60
    # The page retries after Retry-After: then they get in.
    retry_after = max(int(r.headers["Retry-After"]) for r in busy)
    asyncio.run(asyncio.sleep(retry_after))
    with sqlite_server.client() as c:
        for r, name in zip(first, names):
            if r.status_code == 503:
                again = c.post("/auth/login", json={"username": name, "password": sqlite_server.password})
                assert again.status_code == 200, again.text
