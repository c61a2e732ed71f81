"""Failed-login limits per account and per client address (issue 9, item 2), on SQLite and PostgreSQL.

Before: 50 anonymous connections made 312 attempts in 30 s with no lockout,
a logged-in user's ``GET /sessions`` went from 3 ms to 3.9 s median. Now the
failures are counted in the database (so two workers share them), a limit
answers 429 with ``Retry-After`` before any password check, it lasts at most
one window, and the counters are swept as their window passes.
"""

from __future__ import annotations

import asyncio
import time
import uuid
from pathlib import Path

import httpx
import pytest
from sqlalchemy import select

from app.models import LoginFailures

#: The limits are measured against real checks (a flood costs a read, not an argon2 check): real parameters.
REAL_PASSWORD_HASH = True
# Long enough for five failed logins on a loaded 2-core machine (~0.5 s each), short for the sleeps.
WINDOW_S = 6.0


@pytest.fixture(params=["sqlite", "postgres"])
def database_url(request, tmp_path: Path) -> str:
    if request.param == "postgres":
        return request.getfixturevalue("postgres_url")
    return f"sqlite:///{tmp_path / 'shared.sqlite3'}"


def _two_workers(start_live, make_settings, tmp_path: Path, url: str, **limits):
    """Two servers on one database, as two workers of one deployment would be."""
    settings = {"login_window_s": WINDOW_S} | limits
    return [start_live(make_settings(tmp_path / f"w{i}", url, **settings)) for i in range(2)]


def _address() -> str:
    """A loopback address of the test's own (all of 127/8 is loopback), so counters of other tests stay apart."""
    n = uuid.uuid4().int
    return f"127.{n % 250 + 1}.{(n >> 8) % 250 + 1}.{(n >> 16) % 250 + 1}"


def _login(live, name: str, password: str, address: str = "127.0.0.1") -> httpx.Response:
    transport = httpx.HTTPTransport(local_address=address)
    with httpx.Client(base_url=live.api, timeout=20.0, transport=transport) as c:
        return c.post("/auth/login", json={"username": name, "password": password})


def test_an_account_is_limited_on_every_worker_and_only_for_a_window(start_live, make_settings, tmp_path,
                                                                     database_url):
    a, b = _two_workers(start_live, make_settings, tmp_path, database_url,
                        login_max_failures_per_account=3, login_max_failures_per_address=1000)
    name = a.add_user("victim")
    # Failures on both workers add up: 2 on one, 1 on the other.
    assert [_login(w, name, "wrong-password").status_code for w in (a, a, b)] == [401, 401, 401]
    for worker in (a, b):
        limited = _login(worker, name, a.password)  # even the right password, while the limit holds
        assert limited.status_code == 429, limited.text
        assert limited.json()["error"]["code"] == "rate_limited"
        assert 1 <= int(limited.headers["Retry-After"]) <= WINDOW_S
    # Another account from the same address is not affected.
    other = a.add_user("bystander")
    assert _login(a, other, a.password).status_code == 200
    # Never locked out for long: after Retry-After the student gets in.
    time.sleep(int(limited.headers["Retry-After"]) + 0.2)
    assert _login(b, name, a.password).status_code == 200


def test_an_address_is_limited_across_accounts(start_live, make_settings, tmp_path, database_url):
    a, b = _two_workers(start_live, make_settings, tmp_path, database_url,
                        login_max_failures_per_account=100, login_max_failures_per_address=5)
    real = a.add_user("real")
    here, elsewhere = _address(), _address()
    guesses = [_login(a if i % 2 else b, f"nobody-{uuid.uuid4().hex[:6]}", "guess", here).status_code
               for i in range(5)]
    assert guesses == [401] * 5
    limited = _login(b, real, a.password, here)
    assert limited.status_code == 429 and limited.headers["Retry-After"].isdigit()
    assert _login(a, real, a.password, elsewhere).status_code == 200  # the limit is this address's only
    time.sleep(int(limited.headers["Retry-After"]) + 0.2)
    assert _login(a, real, a.password, here).status_code == 200


def test_a_flood_gets_429s_not_password_checks_and_the_table_stays_small(start_live, make_settings, tmp_path,
                                                                           database_url):
    # A window longer than the flood: the limit must bite within it.
    live = start_live(make_settings(tmp_path / "w", database_url, login_window_s=60.0,
                                    login_max_failures_per_account=10, login_max_failures_per_address=10))
    attackers = _address()
    watcher = live.bearer(live.add_user("watcher"))

    async def flood(seconds: float) -> tuple[dict[int, int], list[float]]:
        codes: dict[int, int] = {}
        latencies: list[float] = []
        deadline = time.monotonic() + seconds
        transport = httpx.AsyncHTTPTransport(local_address=attackers, limits=httpx.Limits(max_connections=60))
        async with httpx.AsyncClient(base_url=live.api, timeout=30.0, transport=transport) as bad, \
                httpx.AsyncClient(base_url=live.api, timeout=30.0) as c:
            async def attacker(k: int) -> None:
                while time.monotonic() < deadline:
                    r = await bad.post("/auth/login", json={"username": f"target-{k}", "password": "guess"})
                    codes[r.status_code] = codes.get(r.status_code, 0) + 1

            async def user() -> None:
                while time.monotonic() < deadline:
                    start = time.perf_counter()
                    assert (await c.get("/sessions", headers=watcher)).status_code == 200
                    latencies.append(time.perf_counter() - start)
                    await asyncio.sleep(0.05)

            await asyncio.gather(*(attacker(k) for k in range(50)), user())
        return codes, latencies

    codes, latencies = asyncio.run(flood(4.0))
    # Only the first 10 failures cost a password check (and those checking then); the rest are 429s.
    assert set(codes) <= {401, 429} and codes.get(401, 0) <= 10 + 2 * live.settings.hash_concurrency, codes
    assert codes.get(429, 0) > 2 * codes.get(401, 0), codes
    assert latencies and max(latencies) < 5.0
    with live.app.state.db.session() as s:
        keys = [k for k in s.scalars(select(LoginFailures.key)).all() if k.startswith(("user:target-", "addr:"))
                and (k.startswith("user:") or k == f"addr:{attackers}")]
    assert len(keys) <= 1 + codes[401], keys  # the address and the accounts that were checked, no more


def test_counters_are_swept_as_their_window_passes(start_live, make_settings, tmp_path, database_url):
    live = start_live(make_settings(tmp_path / "w", database_url, login_window_s=1.0))
    here, tag = _address(), uuid.uuid4().hex[:6]
    for k in range(5):
        assert _login(live, f"gone-{tag}-{k}", "guess", here).status_code == 401
    time.sleep(1.2)
    assert _login(live, f"last-{tag}", "guess", here).status_code == 401
    with live.app.state.db.session() as s:
        # One failure after the window: every expired counter went (any test's), only its two are left.
        keys = s.scalars(select(LoginFailures.key)).all()
        assert sorted(k for k in keys if tag in k or here in k) == [f"addr:{here}", f"user:last-{tag}"]
        assert not any(k.startswith("user:gone-") for k in keys)
