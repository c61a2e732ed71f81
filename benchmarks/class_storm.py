"""A class at 9 am: a 200-login storm and a failed-login flood, against a real ``dynolab serve``.

Starts ``dynolab serve`` on loopback (its own process and data directory,
SQLite), with 200 students and one already logged-in "watcher" student, and
prints one JSON document:

- ``baseline``: the watcher's request latency (``GET /auth/me`` and
  ``GET /sessions`` in turn, every 20 ms) with nothing else going on;
- ``storm``: 200 logins sent at once (a 503 is retried after its
  ``Retry-After``, as the page does): wall time until all 200 are in,
  logins/s, how many 503s and 5xx, and the watcher's latency meanwhile;
- ``flood_one_address``: 50 connections sending wrong passwords for
  ``--flood-s`` from one address (the per-address limit answers 429):
  their answers, and the watcher's latency before vs during (ratios);
- ``flood_many_addresses``: the same from 50 loopback addresses with a new
  account name each attempt, so no limit bites and every attempt costs an
  argon2 check: what the hash gate alone bounds;
- server RSS and CPU per phase.

Targets (issue 9): all 200 in, none a 5xx other than a retried 503, the
watcher's p99 under 200 ms during the storm.

Run: ``.venv/bin/python benchmarks/class_storm.py [--students 200] [--flood-s 10]``.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from procstat import launch_server, proc_cpu_s, proc_rss_mb  # noqa: E402

PASSWORD = "benchmark-password"








def _make_students(data_dir: Path, n: int) -> list[str]:
    """``n`` students and a watcher sharing one password hash (one argon2 hash, not ``n``)."""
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
                   for name in names])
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


async def _login(client: httpx.AsyncClient, name: str, deadline: float) -> dict[str, int]:
    codes: dict[str, int] = {}
    while time.monotonic() < deadline:
        r = await client.post("/auth/login", json={"username": name, "password": PASSWORD})
        codes[str(r.status_code)] = codes.get(str(r.status_code), 0) + 1
        if r.status_code != 503:
            break
        await asyncio.sleep(float(r.headers.get("Retry-After", "1")))
    return codes


def _attackers(base: str, many_addresses: bool) -> list[httpx.AsyncClient]:
    """50 clients, made before the flood: making one loads TLS certificates (~25 ms of this process)."""
    clients = []
    for k in range(50):
        address = f"127.0.{1 + k // 250}.{1 + k % 250}" if many_addresses else "127.0.0.1"
        transport = httpx.AsyncHTTPTransport(local_address=address)
        clients.append(httpx.AsyncClient(base_url=base, transport=transport, timeout=60.0))
    return clients


async def _flood(clients: list[httpx.AsyncClient], seconds: float, many_addresses: bool) -> dict[str, int]:
    codes: dict[str, int] = {}
    deadline = time.monotonic() + seconds

    async def attacker(k: int, c: httpx.AsyncClient) -> None:
        n = 0
        while time.monotonic() < deadline:
            user = f"nobody-{k}-{n}" if many_addresses else f"target-{k}"
            r = await c.post("/auth/login", json={"username": user, "password": "wrong-guess"})
            codes[str(r.status_code)] = codes.get(str(r.status_code), 0) + 1
            n += 1

    await asyncio.gather(*(attacker(k, c) for k, c in enumerate(clients)))
    for c in clients:
        await c.aclose()
    return codes


async def main(students: int, flood_s: float, baseline_s: float) -> dict:
    tmp = Path(tempfile.mkdtemp(prefix="dynolab-storm-"))
    names = _make_students(tmp, students)
    server = Server(tmp)
    out: dict = {"students": students, "cores": os.cpu_count(), "database": "sqlite"}
    try:
        limits = httpx.Limits(max_connections=students + 10, max_keepalive_connections=students + 10)
        async with httpx.AsyncClient(base_url=server.base + "/api/v1", timeout=120.0, limits=limits) as c:
            r = await c.post("/auth/token", data={"username": "watcher", "password": PASSWORD})
            token = r.json()["access_token"]

            async def idle() -> None:
                await asyncio.sleep(baseline_s)

            cpu0 = server.cpu_s()
            baseline, _ = await _watch_while(c, token, idle)
            out["baseline"] = {"watcher": _ms(baseline.latencies), "rss_mb": round(server.rss_mb(), 1)}

            async def storm() -> tuple[list[dict[str, int]], float]:
                start = time.monotonic()
                results = await asyncio.gather(*(_login(c, n, start + 120) for n in names))
                return results, time.monotonic() - start

            cpu0 = server.cpu_s()
            watcher, (results, wall_s) = await _watch_while(c, token, storm)
            all_codes: dict[str, int] = {}
            for r in results:
                for k, v in r.items():
                    all_codes[k] = all_codes.get(k, 0) + v
            ok = sum(1 for r in results if "200" in r)
            out["storm"] = {"logins_ok": ok, "wall_s": round(wall_s, 2), "logins_per_s": round(ok / wall_s, 1),
                            "answers": all_codes, "server_errors": sum(v for k, v in all_codes.items()
                                                                       if k.startswith("5") and k != "503"),
                            "watcher": _ms(watcher.latencies), "watcher_errors": watcher.errors,
                            "server_cpu_pct": round(100 * (server.cpu_s() - cpu0) / wall_s, 1),
                            "rss_mb": round(server.rss_mb(), 1)}

            for key, many in (("flood_one_address", False), ("flood_many_addresses", True)):
                clients = _attackers(server.base + "/api/v1", many)
                before, _ = await _watch_while(c, token, idle)
                cpu0, t0 = server.cpu_s(), time.monotonic()
                flood = lambda clients=clients, many=many: _flood(clients, flood_s, many)  # noqa: E731
                during, codes = await _watch_while(c, token, flood)
                wall = time.monotonic() - t0  # the flood's last attempts finish after flood_s
                b, d = _ms(before.latencies), _ms(during.latencies)
                out[key] = {"seconds": flood_s, "wall_s": round(wall, 2), "answers": codes,
                            "attempts_per_s": round(sum(codes.values()) / wall, 1),
                            "watcher_before": b, "watcher_during": d,
                            "p50_ratio": round(d["p50_ms"] / b["p50_ms"], 2),
                            "p99_ratio": round(d["p99_ms"] / b["p99_ms"], 2),
                            "watcher_errors": during.errors,
                            "server_cpu_pct": round(100 * (server.cpu_s() - cpu0) / wall, 1),
                            "rss_mb": round(server.rss_mb(), 1)}
    finally:
        server.stop()
    return out


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--students", type=int, default=200)
    parser.add_argument("--flood-s", type=float, default=10.0)
    parser.add_argument("--baseline-s", type=float, default=3.0)
    args = parser.parse_args()
    print(json.dumps(asyncio.run(main(args.students, args.flood_s, args.baseline_s)), indent=2))
