"""What one watched session costs the server: the 3D view, and two ways to plot.

Scenarios, each for ``--seconds`` with ``--clients`` browsers stood in for by
WebSocket clients in a separate process (so their CPU is not counted):

- ``idle``: a viser server with the rig scene and nothing moving (baseline).
- ``pose_30hz``: the design: the hub poses the rig at 30 Hz from the newest sample.
- ``viser_uplot``: as ``pose_30hz`` plus viser's own uPlot panel (x + 5 series
  × 500 points, float64) reassigned at the scheduler's 25 Hz: viser resends
  every array on each update.
- ``page_stream``: what in-page uPlot needs from the server instead: the sample
  stream's JSON frames (1 kHz rig, 40 samples × all columns per 25 Hz frame),
  encoded once per frame and sent to each client.

Then the same through the real app (``dynolab serve`` in its own process,
``--sessions`` rigs running at 1 kHz), per session: ``app_rigs_only`` (the
baseline: rigs running, nobody watching), ``app_stream_all`` (a stream client
per session, every column), ``app_stream_bench`` (the columns the bench's
uPlot charts read), ``app_view`` (a 3D viewer per session through the relay).

Prints one JSON document: server CPU (% of one core) and bytes/s per client.
Run: ``.venv/bin/python benchmarks/viewers.py [--seconds 8] [--clients 1] [--sessions 5]``.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import math
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from app.viewer import SUBPROTOCOL  # noqa: E402
from app.viewer.host import ViewerHost  # noqa: E402
from app.viewer.hub import compact  # noqa: E402

FRAME_HZ = 25.0
SAMPLE_HZ = 1000.0
PLOT_POINTS = 500


class MovingSession:
    """A stand-in live session: the shaft turns, the brake breathes."""

    id = "bench"
    rig = "fractional"

    def __init__(self) -> None:
        self.t0 = time.monotonic()

    def latest(self) -> dict[str, float]:
        t = time.monotonic() - self.t0
        return {"t": t, "theta": 6.0 * t, "loadcell_force": 20.0 * math.sin(t), "coil_current": 0.1 + 0.1 * math.sin(t)}


def cpu_s() -> float:
    usage = os.times()
    return usage.user + usage.system


async def _count(url: str, subprotocols: list[str] | None, seconds: float) -> int:
    import websockets

    total = 0
    async with websockets.connect(url, subprotocols=subprotocols, max_size=None, compression=None) as ws:
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            try:
                msg = await asyncio.wait_for(ws.recv(), timeout=left)
            except TimeoutError:
                break
            total += len(msg)
    return total


def client_main(url: str, n: int, seconds: float, viser: bool) -> None:
    async def run() -> list[int]:
        subs = [SUBPROTOCOL] if viser else None
        return await asyncio.gather(*(_count(url, subs, seconds) for _ in range(n)))

    print(json.dumps(asyncio.run(run())))


def run_clients(port: int, n: int, seconds: float, viser: bool) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, __file__, "--client", f"ws://127.0.0.1:{port}/", str(n), str(seconds),
                             "1" if viser else "0"], stdout=subprocess.PIPE, text=True)


def measure(port: int, n: int, seconds: float, viser: bool) -> dict[str, float]:
    time.sleep(0.3)  # let the scenario settle
    proc = run_clients(port, n, seconds + 1.0, viser)
    time.sleep(1.0)  # connect and receive the initial scene before measuring
    c0, w0 = cpu_s(), time.monotonic()
    out, _ = proc.communicate(timeout=seconds + 30)
    c1, w1 = cpu_s(), time.monotonic()
    per_client = json.loads(out)
    return {"server_cpu_pct": round(100 * (c1 - c0) / (w1 - w0), 2),
            # bytes include the initial scene; measured over the whole client window.
            "bytes_per_s_per_client": round(sum(per_client) / len(per_client) / (seconds + 1.0))}


def scenario_viser(kind: str, n: int, seconds: float) -> dict[str, float]:
    # The viewer host's servers and pump, run in this process so cpu_s() measures them alone.
    host = ViewerHost()
    session = MovingSession()
    port = host.open("bench", options={"rig": session.rig}, sample=compact(session.latest()))["port"]
    view = host._views["bench"]
    stop = threading.Event()

    def feed() -> None:  # what the app's feeder does for a watched session, at 30 Hz
        while not stop.wait(1.0 / 30.0):
            host.samples({"bench": compact(session.latest())})

    if kind != "idle":  # nobody "watching": nothing is sent
        threading.Thread(target=feed, daemon=True).start()
    if kind == "viser_uplot":
        x = np.linspace(-10.0, 0.0, PLOT_POINTS)
        data = (x, *(np.sin(x + k) for k in range(5)))
        series = ({"label": "t"},) + tuple({"label": f"s{k}"} for k in range(5))
        plot = view.server.gui.add_uplot(data=data, series=series)

        def update() -> None:
            k = 0
            while not stop.wait(1.0 / FRAME_HZ):
                k += 1
                plot.data = (x + k / FRAME_HZ, *(np.sin(x + k * 0.04 + j) for j in range(5)))

        threading.Thread(target=update, daemon=True).start()
    try:
        return measure(port, n, seconds, viser=True)
    finally:
        stop.set()
        host.shutdown()


def scenario_page_stream(n: int, seconds: float) -> dict[str, float]:
    """The sample stream in-page uPlot draws from: one JSON frame per tick, sent to every client."""
    from websockets.asyncio.server import broadcast, serve

    from sim.rigs.fractional.batch import COLUMNS, FractionalBatch, SessionConfig

    batch = FractionalBatch([SessionConfig()], rng=np.random.default_rng(0))
    per_frame = int(SAMPLE_HZ / FRAME_HZ)
    ready = threading.Event()
    state: dict[str, object] = {}

    async def main() -> None:
        clients: set = set()

        async def handler(ws) -> None:
            clients.add(ws)
            try:
                await ws.wait_closed()
            finally:
                clients.discard(ws)

        async with serve(handler, "127.0.0.1", 0, compression=None) as server:
            state["port"] = server.sockets[0].getsockname()[1]
            ready.set()
            start = 0
            while not state.get("stop"):
                out = batch.advance(per_frame)[0]
                frame = {"type": "samples", "start": start, "columns": list(COLUMNS),
                         "data": {c: out[:, j].tolist() for j, c in enumerate(COLUMNS)}, "gap": 0}
                broadcast(clients, json.dumps(frame))
                start += per_frame
                await asyncio.sleep(1.0 / FRAME_HZ)

    thread = threading.Thread(target=lambda: asyncio.run(main()), daemon=True)
    thread.start()
    ready.wait(10)
    try:
        return measure(int(state["port"]), n, seconds, viser=False)
    finally:
        state["stop"] = True
        thread.join(5)


BENCH_COLUMNS = "t,reference,position,theta,velocity,omega,control,brake_torque,loadcell_force"


def _load(name: str):
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name(f"{name}.py"))
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


async def _app_scenarios(n_sessions: int, seconds: float) -> dict[str, dict[str, float]]:
    import tempfile

    import httpx
    from websockets.asyncio.client import connect

    ls = _load("live_sessions")
    viewers = _load("viewer_clients")
    out: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory(prefix="dynolab-viewers-") as tmp:
        names = ls._make_students(Path(tmp), (n_sessions + 1) // 2)
        server = ls.Server(Path(tmp), None)
        try:
            async with httpx.AsyncClient(base_url=server.base + "/api/v1", timeout=60) as http:
                made: list[tuple[str, str]] = []
                for i in range(n_sessions):
                    r = await http.post("/auth/token", data={"username": names[i // 2], "password": ls.PASSWORD})
                    token = r.json()["access_token"]
                    r = await http.post("/sessions", json={"rig": "fractional", "run": True},
                                        headers={"Authorization": f"Bearer {token}"})
                    made.append((r.json()["id"], token))
            ws_base = server.base.replace("http://", "ws://")

            async def stream(sid: str, token: str, columns: str | None, counts: dict, stop: asyncio.Event) -> None:
                query = f"?columns={columns}" if columns else ""
                async with connect(f"{ws_base}/api/v1/sessions/{sid}/stream{query}", max_size=None,
                                   additional_headers={"Authorization": f"Bearer {token}"}) as ws:
                    while not stop.is_set():
                        try:
                            counts[sid] = counts.get(sid, 0) + len(await asyncio.wait_for(ws.recv(), 0.5))
                        except TimeoutError:
                            pass

            async def measure(kind: str) -> None:
                stop, counts = asyncio.Event(), {}
                tasks = []
                ctx = contextlib.nullcontext(None)
                if kind in ("app_stream_all", "app_stream_bench"):
                    cols = BENCH_COLUMNS if kind == "app_stream_bench" else None
                    tasks = [asyncio.create_task(stream(sid, tok, cols, counts, stop)) for sid, tok in made]
                elif kind == "app_view":
                    ctx = viewers.open_viewers(server.base, [s for s, _ in made], dict(made))
                async with ctx as vstats:
                    await asyncio.sleep(2.0)  # connect, first frames, viser servers started
                    b0 = dict(vstats.bytes if vstats else counts)
                    c0, w0 = ls._proc_cpu_s(server.proc.pid), time.monotonic()
                    await asyncio.sleep(seconds)
                    c1, w1 = ls._proc_cpu_s(server.proc.pid), time.monotonic()
                    b1 = dict(vstats.bytes if vstats else counts)
                    stop.set()
                    await asyncio.gather(*tasks, return_exceptions=True)
                per_client = [(b1.get(s, 0) - b0.get(s, 0)) / (w1 - w0) for s, _ in made] if b1 else [0.0]
                out[kind] = {"server_cpu_pct": round(100 * (c1 - c0) / (w1 - w0), 2),
                             "bytes_per_s_per_client": round(sum(per_client) / len(per_client)),
                             "rss_mb": round(ls._proc_rss_mb(server.proc.pid), 1)}

            for kind in ("app_rigs_only", "app_stream_all", "app_stream_bench", "app_view"):
                await measure(kind)
        finally:
            server.stop()
    return out


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--client":
        client_main(sys.argv[2], int(sys.argv[3]), float(sys.argv[4]), sys.argv[5] == "1")
        return
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=8.0)
    parser.add_argument("--clients", type=int, default=1)
    parser.add_argument("--sessions", type=int, default=5, help="running rigs for the app scenarios")
    args = parser.parse_args()
    results = {"seconds": args.seconds, "clients": args.clients, "sessions": args.sessions, "frame_hz": FRAME_HZ,
               "scenarios": {}}
    # viser prints banners on stdout: keep stdout for the JSON.
    with contextlib.redirect_stdout(sys.stderr):
        for kind in ("idle", "pose_30hz", "viser_uplot"):
            results["scenarios"][kind] = scenario_viser(kind, args.clients, args.seconds)
        results["scenarios"]["page_stream"] = scenario_page_stream(args.clients, args.seconds)
        results["app"] = asyncio.run(_app_scenarios(args.sessions, args.seconds))
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
