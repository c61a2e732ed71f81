"""A class at 9 am: a 200-login storm and failed-login floods, against a real ``dynolab serve``.

Starts ``dynolab serve`` on loopback (its own process and data directory,
SQLite), with 200 students and one already logged-in "watcher" student, and
prints one JSON document:

- ``baseline``: the watcher's request latency (``GET /auth/me`` and
  ``GET /sessions`` in turn, every 20 ms) with nothing else going on, and a
  returning student's login (with its device cookie) on the idle server;
- ``storm``: 200 logins sent at once (a 503 is retried after its
  ``Retry-After``, as the page does), run to its end: wall time until the
  last is in, logins/s, the answers, each request's latency and each
  student's time until logged in (distributions), and the watcher's latency
  meanwhile;
- ``flood_one_address``: 50 connections sending wrong passwords for
  ``--flood-s`` from one address (the per-address limit answers 429):
  their answers, and the watcher's latency before vs during (ratios);
- ``flood_many_addresses``: the red-team's flood (issue 20): wrong passwords
  for random accounts (students and nobodies) from ``--flood-addresses``
  loopback addresses, one connection each, Retry-After ignored. Meanwhile a
  returning student logs in with their device cookie every 2 s (against the
  idle baseline's login), a new device logs in as the page does (its first
  ``Retry-After`` and its time until in), and the watcher as above;
- server RSS and CPU per phase.

Targets: all 200 in, none a 5xx other than a retried 503, the watcher's p99
under 200 ms during the storm (issue 9); during the flood a returning
student in under 2 s, a new device within its first Retry-After (issue 20).

Run: ``.venv/bin/python benchmarks/class_storm.py [--students 200] [--flood-s 20]``.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import httpx
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from procstat import launch_server, proc_cpu_s, proc_rss_mb  # noqa: E402

PASSWORD = "benchmark-password"


def _make_students(data_dir: Path, n: int) -> list[str]:
    """``n`` students, a watcher and a returning student sharing one password hash (one argon2 hash, not ``n``)."""
    from app.bootstrap import add_user
    from app.db import Database
    from app.models import User
    from app.security import hash_password
    from app.settings import Settings

    settings = Settings(data_dir=data_dir, demo=False).resolved()
    db = Database(settings.database_url)
    db.migrate()
    names = [f"student{i:03d}" for i in range(n)]
    password_hash = hash_password(PASSWORD)
    with db.session() as s:
        course_id = add_user(s, "watcher", PASSWORD, "student", "storm").course_id
        s.add_all([User(username=name, password_hash=password_hash, role="student", course_id=course_id)
                   for name in [*names, "returning"]])
    db.dispose()
    return names


class Server:
    def __init__(self, data_dir: Path):
        self.proc, self.port, self.log = launch_server(data_dir, {})
        self.base = f"http://127.0.0.1:{self.port}"

    def cpu_s(self) -> float:
        return proc_cpu_s(self.proc.pid)

    def rss_mb(self) -> float:
        return proc_rss_mb(self.proc.pid)

    def stop(self) -> None:
        self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.log.close()


def _ms(values: list[float]) -> dict[str, float]:
    if not values:
        return {"n": 0}
    a = np.asarray(values) * 1e3
    return {"n": len(a), "p50_ms": round(float(np.percentile(a, 50)), 1),
            "p99_ms": round(float(np.percentile(a, 99)), 1), "max_ms": round(float(a.max()), 1)}


class Watcher:
    """A logged-in student's requests, every 20 ms, while ``running``."""

    def __init__(self, client: httpx.AsyncClient, token: str):
        self.client = client
        self.headers = {"Authorization": f"Bearer {token}"}
        self.latencies: list[float] = []
        self.errors = 0

    async def run(self, stop: asyncio.Event) -> None:
        paths = ("/auth/me", "/sessions")
        k = 0
        while not stop.is_set():
            start = time.perf_counter()
            r = await self.client.get(paths[k % 2], headers=self.headers)
            self.latencies.append(time.perf_counter() - start)
            self.errors += r.status_code != 200
            k += 1
            await asyncio.sleep(0.02)


async def _watch_while(client: httpx.AsyncClient, token: str, work) -> tuple[Watcher, object]:
    stop = asyncio.Event()
    watcher = Watcher(client, token)
    task = asyncio.create_task(watcher.run(stop))
    try:
        result = await work()
    finally:
        stop.set()
        await task
    return watcher, result


@dataclass
class LoginTrace:
    """One student's login: each request's latency and answer, and the time until the 200."""

    latencies: list[float] = field(default_factory=list)
    codes: dict[str, int] = field(default_factory=dict)
    elapsed_s: float = float("nan")
    first_retry_after_s: float | None = None


async def _login(client: httpx.AsyncClient, name: str, give_up_s: float = 600.0) -> LoginTrace:
    """The page's behaviour: after a 503 or 429 wait its Retry-After and try again, until a 200 or ``give_up_s``."""
    trace, start = LoginTrace(), time.monotonic()
    while time.monotonic() - start < give_up_s:
        sent = time.perf_counter()
        try:
            r = await client.post("/auth/login", json={"username": name, "password": PASSWORD})
        except httpx.TimeoutException:  # unanswered for the client's whole timeout: counted, and tried again
            trace.latencies.append(time.perf_counter() - sent)
            trace.codes["timeout"] = trace.codes.get("timeout", 0) + 1
            continue
        trace.latencies.append(time.perf_counter() - sent)
        trace.codes[str(r.status_code)] = trace.codes.get(str(r.status_code), 0) + 1
        if r.status_code not in (429, 503):
            if r.status_code == 200:
                trace.elapsed_s = time.monotonic() - start
            break
        wait = float(r.headers.get("Retry-After", "1"))
        if trace.first_retry_after_s is None:
            trace.first_retry_after_s = wait
        await asyncio.sleep(wait)
    return trace


def _sum_codes(traces: list[LoginTrace]) -> dict[str, int]:
    codes: dict[str, int] = {}
    for t in traces:
        for k, v in t.codes.items():
            codes[k] = codes.get(k, 0) + v
    return codes


def _attackers(base: str, addresses: int, one_address: bool) -> list[httpx.AsyncClient]:
    """One client per attacker, made before the flood: making one loads TLS certificates (~25 ms of this process)."""
    clients = []
    for k in range(addresses):
        address = "127.0.0.1" if one_address else f"127.20.{1 + k // 250}.{1 + k % 250}"
        transport = httpx.AsyncHTTPTransport(local_address=address)
        clients.append(httpx.AsyncClient(base_url=base, transport=transport, timeout=30.0))
    return clients


async def _flood(clients: list[httpx.AsyncClient], seconds: float, targets: list[str] | None) -> dict[str, int]:
    """Wrong passwords as fast as answered; ``targets``: random accounts to try (None: one account per client)."""
    codes: dict[str, int] = {}
    deadline = time.monotonic() + seconds
    rng = random.Random(20)

    async def attacker(k: int, c: httpx.AsyncClient) -> None:
        while time.monotonic() < deadline:
            user = rng.choice(targets) if targets else f"target-{k}"
            try:
                r = await c.post("/auth/login", json={"username": user, "password": "wrong-guess"})
                code = str(r.status_code)
            except httpx.TimeoutException:
                code = "timeout"
            codes[code] = codes.get(code, 0) + 1

    await asyncio.gather(*(attacker(k, c) for k, c in enumerate(clients)))
    for c in clients:
        await c.aclose()
    return codes


async def _logins_every(browser: httpx.AsyncClient, name: str, until: asyncio.Event,
                        every_s: float = 2.0) -> list[LoginTrace]:
    """A returning student on their own browser (its device cookie kept) logging in every ``every_s``."""
    traces = []
    while not until.is_set():
        traces.append(await _login(browser, name, give_up_s=60.0))
        await asyncio.sleep(every_s)
    return traces


def _times(traces: list[LoginTrace]) -> dict[str, float]:
    return _ms([t.elapsed_s for t in traces if t.elapsed_s == t.elapsed_s]) | {
        "not_in": sum(1 for t in traces if t.elapsed_s != t.elapsed_s)}


async def main(students: int, flood_s: float, baseline_s: float, flood_addresses: int) -> dict:
    tmp = Path(tempfile.mkdtemp(prefix="dynolab-storm-"))
    names = _make_students(tmp, students)
    server = Server(tmp)
    api = server.base + "/api/v1"
    out: dict = {"students": students, "cores": os.cpu_count(), "database": "sqlite"}
    try:
        limits = httpx.Limits(max_connections=students + 10, max_keepalive_connections=students + 10)
        async with httpx.AsyncClient(base_url=api, timeout=120.0, limits=limits) as c, \
                httpx.AsyncClient(base_url=api, timeout=120.0) as returning_browser, \
                httpx.AsyncClient(base_url=api, timeout=120.0) as new_browser:
            r = await c.post("/auth/token", data={"username": "watcher", "password": PASSWORD})
            token = r.json()["access_token"]

            async def idle() -> None:
                await asyncio.sleep(baseline_s)

            async def idle_logins() -> list[LoginTrace]:
                return [await _login(returning_browser, "returning") for _ in range(5)]

            baseline, _ = await _watch_while(c, token, idle)
            _, idle_traces = await _watch_while(c, token, idle_logins)
            out["baseline"] = {"watcher": _ms(baseline.latencies), "rss_mb": round(server.rss_mb(), 1),
                               "returning_login": _times(idle_traces)}

            async def storm() -> tuple[list[LoginTrace], float]:
                start = time.monotonic()
                results = await asyncio.gather(*(_login(c, n) for n in names))
                return results, time.monotonic() - start

            cpu0 = server.cpu_s()
            watcher, (results, wall_s) = await _watch_while(c, token, storm)
            all_codes = _sum_codes(results)
            ok = sum(1 for r in results if "200" in r.codes)
            out["storm"] = {"logins_ok": ok, "wall_s": round(wall_s, 2), "logins_per_s": round(ok / wall_s, 1),
                            "answers": all_codes, "server_errors": sum(v for k, v in all_codes.items()
                                                                       if k.startswith("5") and k != "503"),
                            "request_latency": _ms([x for r in results for x in r.latencies]),
                            "time_to_login": _times(results),
                            "watcher": _ms(watcher.latencies), "watcher_errors": watcher.errors,
                            "server_cpu_pct": round(100 * (server.cpu_s() - cpu0) / wall_s, 1),
                            "rss_mb": round(server.rss_mb(), 1)}

            # Random accounts of the roster and names of nobody, as the red-team sent.
            targets = names + [f"nobody-{k}" for k in range(len(names))]
            for key, addresses, one in (("flood_one_address", 50, True),
                                        ("flood_many_addresses", flood_addresses, False)):
                clients = _attackers(api, addresses, one)
                before, _ = await _watch_while(c, token, idle)
                cpu0, t0 = server.cpu_s(), time.monotonic()
                stop = asyncio.Event()

                async def flood(clients=clients, one=one, stop=stop) -> tuple:  # type: ignore[no-untyped-def]
                    async def attack() -> dict[str, int]:
                        try:
                            return await _flood(clients, flood_s, None if one else targets)
                        finally:
                            stop.set()

                    async def new_device() -> LoginTrace | None:
                        if one:
                            return None
                        await asyncio.sleep(min(3.0, flood_s / 4))
                        return await _login(new_browser, names[-1])

                    return await asyncio.gather(attack(), _logins_every(returning_browser, "returning", stop),
                                                new_device())

                during, (codes, returning, newcomer) = await _watch_while(c, token, flood)
                wall = time.monotonic() - t0  # the flood's last attempts (and the newcomer) finish after flood_s
                b, d = _ms(before.latencies), _ms(during.latencies)
                out[key] = {"seconds": flood_s, "addresses": 1 if one else addresses, "wall_s": round(wall, 2),
                            "answers": codes, "attempts_per_s": round(sum(codes.values()) / wall, 1),
                            "watcher_before": b, "watcher_during": d,
                            "p50_ratio": round(d["p50_ms"] / b["p50_ms"], 2),
                            "p99_ratio": round(d["p99_ms"] / b["p99_ms"], 2),
                            "watcher_errors": during.errors,
                            "returning_login": _times(returning) | {"answers": _sum_codes(returning)},
                            "server_cpu_pct": round(100 * (server.cpu_s() - cpu0) / wall, 1),
                            "rss_mb": round(server.rss_mb(), 1)}
                if newcomer is not None:
                    out[key]["new_device_login"] = {"s": round(newcomer.elapsed_s, 2), "answers": newcomer.codes,
                                                    "first_retry_after_s": newcomer.first_retry_after_s}
    finally:
        server.stop()
    return out


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--students", type=int, default=200)
    parser.add_argument("--flood-s", type=float, default=20.0)
    parser.add_argument("--flood-addresses", type=int, default=200)
    parser.add_argument("--baseline-s", type=float, default=3.0)
    args = parser.parse_args()
    print(json.dumps(asyncio.run(main(args.students, args.flood_s, args.baseline_s, args.flood_addresses)),
                     indent=2))
