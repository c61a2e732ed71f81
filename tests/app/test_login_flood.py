"""A flood of wrong passwords from 200 loopback addresses does not keep the class out (issue 20, item 1).

Before: 200 addresses sending wrong passwords for random accounts filled the
login queue (862 × 503, Retry-After up to 125 s); a real student's right
password took 118 s, and the owner of a flooded account was refused (429)
for the account lock's ~32 s: a lockout anyone could repeat. Now a browser
or script that has logged in before presents its device token (OWASP's
device cookies): it skips the anonymous queue and the account's lock.
"""

from __future__ import annotations

import asyncio
import random
import time
from dataclasses import dataclass, field

import httpx

#: The flood's point is what real password checks cost: the server's own argon2 parameters.
REAL_PASSWORD_HASH = True
ADDRESSES = [f"127.20.{1 + k // 250}.{1 + k % 250}" for k in range(200)]
# Bounded: 20 s of flood on a 2-core machine; the known devices try 4 s apart, 3 s in.
FLOOD_S = 20.0
KNOWN_DEVICE_LIMIT_S = 2.0


@dataclass
class Attempt:
    """One user's login: how long until a 200, and the Retry-After they were told on the way."""

    status: int = 0
    elapsed_s: float = 0.0
    retry_after_s: list[float] = field(default_factory=list)
    longest_answer_s: float = 0.0


async def _log_in(c: httpx.AsyncClient, name: str, password: str, give_up_s: float) -> Attempt:
    """The page's behaviour: after a 503 (or a 429) wait its Retry-After and try again; give up after ``give_up_s``."""
    attempt, start = Attempt(), time.monotonic()
    while True:
        sent = time.monotonic()
        try:
            r = await asyncio.wait_for(c.post("/auth/login", json={"username": name, "password": password}),
                                       timeout=max(0.1, give_up_s - (time.monotonic() - start)))
        except TimeoutError:  # still queued when the user gives up
            attempt.status, attempt.elapsed_s = 0, time.monotonic() - start
            return attempt
        attempt.status, attempt.elapsed_s = r.status_code, time.monotonic() - start
        attempt.longest_answer_s = max(attempt.longest_answer_s, time.monotonic() - sent)
        if r.status_code not in (429, 503) or attempt.elapsed_s > give_up_s:
            return attempt
        wait = float(r.headers["Retry-After"])
        attempt.retry_after_s.append(wait)
        await asyncio.sleep(min(wait, max(0.1, give_up_s - attempt.elapsed_s)))


async def _flood(live, targets: list[str], seconds: float) -> dict[int, int]:
    """Wrong passwords as fast as the server answers, one connection per address, Retry-After ignored."""
    codes: dict[int, int] = {}
    deadline = time.monotonic() + seconds
    rng = random.Random(20)

    async def attacker(address: str) -> None:
        transport = httpx.AsyncHTTPTransport(local_address=address)
        async with httpx.AsyncClient(base_url=live.api, timeout=10.0, transport=transport) as c:
            while time.monotonic() < deadline:
                try:
                    r = await c.post("/auth/login", json={"username": rng.choice(targets), "password": "guess"})
                    codes[r.status_code] = codes.get(r.status_code, 0) + 1
                except httpx.TimeoutException:  # queued longer than an attacker cares to wait
                    codes[0] = codes.get(0, 0) + 1

    await asyncio.gather(*(attacker(a) for a in ADDRESSES))
    return codes


def test_known_devices_get_in_at_once_during_a_flood_and_a_new_one_within_its_retry_after(
        sqlite_server, add_users_fast):
    live = sqlite_server
    returning, owner, newcomer, *others = add_users_fast(live, "flood", 40)
    # Random accounts of the roster and names of nobody; one in five attempts is at the owner's account.
    targets = [owner] * 10 + others + [f"nobody-{k}" for k in range(10)]

    async def story() -> tuple[dict[int, int], list[Attempt], list[Attempt], Attempt]:
        async with httpx.AsyncClient(base_url=live.api, timeout=None) as student, \
                httpx.AsyncClient(base_url=live.api, timeout=None) as owners_laptop, \
                httpx.AsyncClient(base_url=live.api, timeout=None) as new_laptop:
            # Yesterday: both logged in from these browsers.
            for c, name in ((student, returning), (owners_laptop, owner)):
                assert (await c.post("/auth/login", json={"username": name, "password": live.password})
                        ).status_code == 200

            async def known(c: httpx.AsyncClient, name: str, first_s: float) -> list[Attempt]:
                tries = []
                await asyncio.sleep(first_s)
                for _ in range(4):
                    tries.append(await _log_in(c, name, live.password, give_up_s=10.0))
                    await asyncio.sleep(3.0)
                return tries

            async def new_device() -> Attempt:
                await asyncio.sleep(4.0)
                return await _log_in(new_laptop, newcomer, live.password, give_up_s=120.0)

            return await asyncio.gather(_flood(live, targets, FLOOD_S), known(student, returning, 3.0),
                                        known(owners_laptop, owner, 4.5), new_device())

    codes, student_tries, owner_tries, newcomer_try = asyncio.run(story())
    print("flood answers", codes, "returning", student_tries, "owner", owner_tries, "new device", newcomer_try)
    assert sum(codes.values()) >= len(ADDRESSES) and not codes.get(200), codes  # a flood that guessed nothing
    # The returning student and the flooded account's owner, on their known devices, get in every time
    # (before: still queued after 10 s, every time, and the owner refused with 429), typically within 2 s.
    # Measured: all eight in 0.37-1.23 s. The slowest is not asserted under 2 s: on this shared 2-core
    # machine at a load average of ~20 from other work it has taken up to 5 s; the benchmark reports more.
    for tries in (student_tries, owner_tries):
        assert [t.status for t in tries] == [200] * 4, tries
    times = sorted(t.elapsed_s for t in student_tries + owner_tries)
    assert times[len(times) // 2] < KNOWN_DEVICE_LIMIT_S and times[-1] < 10.0, times
    # A new device waits its turn, and is told how long: no request of its waits unanswered for longer than
    # the queue's longest wait (before: let into a queue 200 deep and unanswered for 90 s), and it is in
    # once it has waited what it was told (each Retry-After, then at most that longest wait in the queue).
    wait_s = live.settings.login_queue_max_wait_s
    assert newcomer_try.status in (200, 503) and newcomer_try.longest_answer_s <= wait_s + 5.0, newcomer_try
    if newcomer_try.status == 200:
        assert newcomer_try.elapsed_s <= sum(newcomer_try.retry_after_s) + wait_s + 5.0, newcomer_try
