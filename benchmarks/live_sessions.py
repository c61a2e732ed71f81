"""Live sessions under load: N rigs at 1 kHz, each with a streaming WebSocket client.

Starts ``dynolab serve`` on loopback (its own process and data directory),
logs in students (two rigs each, the per-student limit), and for each N
runs N sessions with one streaming client apiece for ``--seconds``. Prints
one JSON document; per N:

- ``real_time_factor``: simulated seconds the scheduler stepped every session / wall seconds (all
  running sessions of one sample period step together), with the real time it gave up and its late
  ticks and the mean time one tick's stepping and recording took (on the engine thread);
- ``latency_ms``: p50/p99 from the moment a frame's newest sample was due in
  real time to its receipt, and the same for the frame's oldest sample;
- ``samples_lost``: samples skipped (gaps) or missing (index discontinuities);
- server CPU (% of one core) and RSS, client CPU.

The baseline, in the same run, is the idle server (no sessions). Targets on
the 2-core machine: N = 200 holds real time, p99 ≤ 100 ms, no sample lost.
``--viewers`` also connects a 3D viewer per session for N ≤ 50 through the
hook in ``benchmarks/viewer_clients.py`` (``open_viewers``), when it exists.

Run: ``.venv/bin/python benchmarks/live_sessions.py [--sessions 10,50,100,200] [--seconds 10]``.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import gc
import importlib.util
import json
import os
import resource
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np
import orjson
from websockets.asyncio.client import connect

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from procstat import children_cpu_s, launch_server, proc_cpu_s, proc_rss_mb  # noqa: E402

PASSWORD = "benchmark-password"










def _self_cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _make_students(data_dir: Path, n: int) -> list[str]:
    from app.bootstrap import add_user
    from app.db import Database
    from app.settings import Settings

    settings = Settings(data_dir=data_dir, demo=False).resolved()
    db = Database(settings.database_url)
    db.migrate()
    names = [f"bench{i:03d}" for i in range(n)]
    with db.session() as s:
        for name in names:
            add_user(s, name, PASSWORD, "student", "bench")
        add_user(s, "bench-instructor", PASSWORD, "instructor", "bench")
    db.dispose()
    return names


class Server:
    def __init__(self, data_dir: Path, tick_s: float | None):
        env = {"DYNOLAB_IDLE_TIMEOUT_S": "600"}
        if tick_s:
            env["DYNOLAB_TICK_S"] = str(tick_s)
        self.proc, self.port, self.log = launch_server(data_dir, env)
        self.base = f"http://127.0.0.1:{self.port}"

    def stop(self) -> None:
        self.proc.send_signal(signal.SIGINT)
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.log.close()


class StreamStats:
    def __init__(self, dt: float):
        self.dt = dt
        self.first: int | None = None
        self.next: int | None = None
        self.lost = 0
        self.frames = 0
        self.newest_lat: list[float] = []
        self.oldest_lat: list[float] = []
        self.measuring = False
        self.start_index = 0
        self.end_index = 0

    def take(self, frame: dict, received: float) -> None:
        n = len(frame["data"]["t"])
        start = frame["start"]
        if self.measuring:
            if self.next is not None:
                self.lost += max(0, start - self.next)  # frame["gap"] plus anything else missing
            self.frames += 1
            newest = received - frame["due_s"]
            self.newest_lat.append(newest)
            self.oldest_lat.append(newest + (n - 1) * self.dt)
            self.end_index = start + n
        self.next = start + n


async def _client(url: str, stats: StreamStats, stop: asyncio.Event) -> None:
    async with connect(url, max_size=None, compression=None, open_timeout=60) as ws:
        while not stop.is_set():
            try:
                raw = await asyncio.wait_for(ws.recv(), 1.0)
            except TimeoutError:
                continue
            received = time.time()
            frame = orjson.loads(raw)
            if frame["type"] == "samples":
                stats.take(frame, received)


def _pct(values: list[float], q: float) -> float | None:
    return round(float(np.percentile(values, q)) * 1e3, 2) if values else None


async def _server_stats(http: httpx.AsyncClient, watcher: str) -> dict:
    """The scheduler's own count: every running session of a group advances by the group's steps."""
    return (await http.get("/server/stats", headers={"Authorization": f"Bearer {watcher}"})).json()


def _steps(stats: dict) -> dict[tuple[str, float], int]:
    return {(g["rig"], g["sample_period_s"]): g["steps"] for g in stats["groups_detail"]}


async def run_level(server: Server, tokens: list[str], watcher: str, n: int, seconds: float, warmup_s: float,
                    dt: float, viewers: bool) -> dict:
    api = server.base + "/api/v1"
    limits = httpx.Limits(max_connections=32)
    async with httpx.AsyncClient(base_url=api, timeout=60, limits=limits) as http:
        async def create(i: int) -> tuple[str, str]:
            token = tokens[i // 2]
            r = await http.post("/sessions", json={"rig": "fractional", "run": True,
                                                   "setup": {"rig": {"sample_period_s": dt}},
                                                   "name": f"bench {i}"},
                                headers={"Authorization": f"Bearer {token}"})
            r.raise_for_status()
            return r.json()["id"], token

        made = await asyncio.gather(*(create(i) for i in range(n)))
        stop = asyncio.Event()
        stats = [StreamStats(dt) for _ in made]
        ws_base = server.base.replace("http://", "ws://") + "/api/v1"

        async def ticket(token: str) -> str:  # a socket takes a one-use ticket, never the bearer, in its URL
            r = await http.post("/auth/ws-ticket", headers={"Authorization": f"Bearer {token}"})
            r.raise_for_status()
            return r.json()["ticket"]

        tickets = await asyncio.gather(*(ticket(tok) for _, tok in made))
        clients = [asyncio.create_task(_client(f"{ws_base}/sessions/{sid}/stream?ticket={t}", st, stop))
                   for (sid, _), t, st in zip(made, tickets, stats)]
        viewer_note = None
        viewer_ctx = contextlib.nullcontext()
        if viewers:
            hook = _viewer_hook()
            if hook is None:
                viewer_note = "hook missing: add open_viewers() to benchmarks/viewer_clients.py"
            else:
                viewer_ctx = hook(server.base, [sid for sid, _ in made], {sid: tok for sid, tok in made})
                viewer_note = "connected"
        async with viewer_ctx as viewer_stats:
            await asyncio.sleep(warmup_s)
            # The clients are the instrument: no collector pauses in them while they measure.
            gc.collect()
            gc.disable()
            for st in stats:
                st.measuring = True
                st.start_index = st.next or 0
            stats0 = await _server_stats(http, watcher)
            cpu0, self0, t0 = proc_cpu_s(server.proc.pid), _self_cpu_s(), time.monotonic()
            kids0 = children_cpu_s(server.proc.pid)
            rss = []
            while time.monotonic() - t0 < seconds:
                await asyncio.sleep(min(1.0, seconds - (time.monotonic() - t0)))
                rss.append(proc_rss_mb(server.proc.pid))
            wall = time.monotonic() - t0
            stats1 = await _server_stats(http, watcher)
            cpu1, self1 = proc_cpu_s(server.proc.pid), _self_cpu_s()
            kids1 = children_cpu_s(server.proc.pid)
            gc.enable()
            for st in stats:
                st.measuring = False
            stop.set()
            await asyncio.gather(*clients, return_exceptions=True)
        crashed = sum(1 for c in clients if c.exception() is not None)

        async def remove(sid: str, token: str) -> None:
            await http.delete(f"/sessions/{sid}", headers={"Authorization": f"Bearer {token}"})

        await asyncio.gather(*(remove(sid, tok) for sid, tok in made))

    steps0, steps1 = _steps(stats0), _steps(stats1)
    server_wall = stats1["now_s"] - stats0["now_s"]
    recorded = [(steps1[key] - steps0.get(key, 0)) * dt for key in steps1]
    sim = [(st.end_index - st.start_index) * dt for st in stats]  # what the clients received
    newest = [x for st in stats for x in st.newest_lat]
    oldest = [x for st in stats for x in st.oldest_lat]
    out = {
        "sessions": n,
        "seconds": round(wall, 2),
        "real_time_factor": round(min(recorded) / server_wall, 4),
        "real_time_given_up_s": round(stats1["dropped_s"] - stats0["dropped_s"], 3),
        "late_ticks": stats1["late_ticks"] - stats0["late_ticks"],
        "mean_step_ms": round(1e3 * (stats1["step_s_total"] - stats0["step_s_total"])
                              / max(1, stats1["ticks"] - stats0["ticks"]), 2),
        "latency_ms": {"newest_sample_p50": _pct(newest, 50), "newest_sample_p99": _pct(newest, 99),
                       "oldest_sample_p50": _pct(oldest, 50), "oldest_sample_p99": _pct(oldest, 99),
                       "max": _pct(oldest, 100)},
        "samples_streamed": int(round(sum(sim) / dt)),
        "samples_lost": int(sum(st.lost for st in stats)),
        "frames": sum(st.frames for st in stats),
        "clients_failed": crashed,
        "server_cpu_pct": round(100 * (cpu1 - cpu0) / wall, 1),
        # The viewer host (viser's servers and the pose pump) is a child process of the server.
        "viewer_host_cpu_pct": round(100 * (kids1 - kids0) / wall, 1),
        "server_rss_mb": round(max(rss), 1) if rss else None,
        "client_cpu_pct": round(100 * (self1 - self0) / wall, 1),
    }
    if viewer_note:
        out["viewers"] = {"status": viewer_note}
        if viewer_stats is not None:
            out["viewers"].update({"connected": len(getattr(viewer_stats, "frames", {})),
                                   "frames": sum(getattr(viewer_stats, "frames", {}).values()),
                                   "errors": len(getattr(viewer_stats, "errors", []))})
    return out


def _viewer_hook():
    path = ROOT / "benchmarks" / "viewer_clients.py"
    if not path.exists():
        return None
    spec = importlib.util.spec_from_file_location("viewer_clients", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return getattr(module, "open_viewers", None)


async def main_async(args: argparse.Namespace) -> dict:
    levels = [int(x) for x in args.sessions.split(",")]
    with tempfile.TemporaryDirectory(prefix="dynolab-bench-") as tmp:
        data = Path(tmp)
        students = _make_students(data, (max(levels) + 1) // 2)
        server = Server(data, args.tick_s)
        try:
            async with httpx.AsyncClient(base_url=server.base + "/api/v1", timeout=60) as http:
                async def login(name: str) -> str:
                    r = await http.post("/auth/token", data={"username": name, "password": PASSWORD})
                    r.raise_for_status()
                    return r.json()["access_token"]
                tokens = [await login(name) for name in students]
                watcher = await login("bench-instructor")
            cpu0, t0 = proc_cpu_s(server.proc.pid), time.monotonic()
            await asyncio.sleep(2.0)
            baseline = {"server_cpu_pct": round(100 * (proc_cpu_s(server.proc.pid) - cpu0)
                                                / (time.monotonic() - t0), 1),
                        "server_rss_mb": round(proc_rss_mb(server.proc.pid), 1)}
            runs = []
            for n in levels:
                runs.append(await run_level(server, tokens, watcher, n, args.seconds, args.warmup, args.sample_period,
                                            args.viewers and n <= 50))
                print(json.dumps(runs[-1]), file=sys.stderr)
        finally:
            server.stop()
    top = runs[-1]
    return {
        "benchmark": "live_sessions",
        "machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0]},
        "config": {"sample_period_s": args.sample_period, "seconds": args.seconds, "warmup_s": args.warmup,
                   "tick_s": args.tick_s or "server default", "columns": "all", "transport": "loopback"},
        "baseline_idle_server": baseline,
        "runs": runs,
        "target": {"sessions": top["sessions"],
                   "holds_real_time": top["real_time_factor"] >= 0.99 and top["real_time_given_up_s"] == 0,
                   "p99_latency_le_100ms": (top["latency_ms"]["oldest_sample_p99"] or 1e9) <= 100,
                   "no_sample_lost": top["samples_lost"] == 0},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sessions", default="10,50,100,200", help="comma-separated N values")
    parser.add_argument("--seconds", type=float, default=10.0, help="measured seconds per N")
    parser.add_argument("--warmup", type=float, default=2.0, help="seconds before measuring")
    parser.add_argument("--sample-period", type=float, default=1e-3, help="rig sample period (s)")
    parser.add_argument("--tick-s", type=float, default=None, help="override DYNOLAB_TICK_S")
    parser.add_argument("--viewers", action="store_true", help="also connect 3D viewers for N <= 50 (hook)")
    args = parser.parse_args()
    print(json.dumps(asyncio.run(main_async(args)), indent=2))


if __name__ == "__main__":
    main()
