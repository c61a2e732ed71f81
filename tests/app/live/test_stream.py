"""The sample stream: lossless and in order, resumable, and a slow client only hurts itself."""

from __future__ import annotations

import asyncio
import csv
import io
import socket
import time

import numpy as np
import orjson
import pytest
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

SERVER_SETTINGS = {"stream_max_lag_s": 0.5, "max_live_per_student": 4}


@pytest.fixture
def rig(sqlite_server):
    """A student's client and a stopped session."""
    name, c = sqlite_server.user_client()
    sid = c.post("/sessions", json={"rig": "fractional", "recording": True}).json()["id"]
    token = sqlite_server.token(name)
    # A fresh ticket for each socket: url("from=0") is the stream's URL with that query.
    yield c, sid, lambda query="": sqlite_server.stream_url(sid, token, query)
    c.delete(f"/sessions/{sid}")
    c.close()


def sample_frames(frames):
    return [f for f in frames if f["type"] == "samples"]


def _contiguous(frames, start: int = 0) -> int:
    expected = start
    for f in frames:
        assert f["gap"] == 0, f"unexpected gap {f['gap']}"
        assert f["start"] == expected, (f["start"], expected)
        n = {len(v) for v in f["data"].values()}
        assert len(n) == 1
        expected += n.pop()
    return expected


def _csv_columns(text: str) -> dict[str, np.ndarray]:
    rows = list(csv.reader(io.StringIO("\n".join(ln for ln in text.splitlines() if not ln.startswith("#")))))
    names = [h.split(" [")[0] for h in rows[0]]
    data = np.array(rows[1:], dtype=float)
    return {n: data[:, j] for j, n in enumerate(names)}


def test_stream_is_lossless_and_matches_the_recording(rig, collect_frames):
    c, sid, url = rig

    async def go():
        task = asyncio.create_task(collect_frames(url("from=0"), until_samples=2500, seconds=10))
        await asyncio.sleep(0.2)
        c.patch(f"/sessions/{sid}", json={"action": "run"})
        return await task

    frames = asyncio.run(go())
    assert frames[0]["type"] == "status" and frames[0]["columns"][0] == "t"
    samples = sample_frames(frames)
    end = _contiguous(samples)
    assert end >= 2500
    c.patch(f"/sessions/{sid}", json={"action": "stop"})
    recorded = _csv_columns(c.get(f"/sessions/{sid}/recording.csv").text)
    assert np.array_equal(recorded["index"][:end], np.arange(end))
    assert "afc.theta1" in samples[0]["columns"] and "afc.theta1" not in recorded  # the PID rig records its own
    for name in (c for c in samples[0]["columns"] if c in recorded):
        streamed = np.concatenate([f["data"][name] for f in samples])
        if name == "t":  # the CSV's t is rounded to the sample period (1 ms), the stream's is the rig's sum
            assert np.allclose(streamed, recorded[name][:end], rtol=0, atol=1e-12)
        else:
            assert np.array_equal(streamed, recorded[name][:end]), name
    # Control-rate lossless: one sample per period of the rig's time.
    t = recorded["t"][:end]
    assert np.allclose(np.diff(t), 1e-3, atol=1e-9)


def test_frames_arrive_soon_after_their_samples_were_due(rig):
    c, sid, url = rig
    c.patch(f"/sessions/{sid}", json={"action": "run"})

    async def go():
        lat = []
        async with connect(url()) as ws:
            end = time.monotonic() + 1.5
            while time.monotonic() < end:
                f = orjson.loads(await ws.recv())
                if f["type"] == "samples":
                    lat.append(time.time() - f["due_s"])
        return lat

    lat = asyncio.run(go())
    assert len(lat) > 20
    assert np.median(lat) < 0.1


def test_reconnect_resumes_from_the_last_index(rig, frames_of):
    c, sid, url = rig
    c.patch(f"/sessions/{sid}", json={"action": "run"})
    first = sample_frames(frames_of(url("from=0"), until_samples=500, seconds=5))
    have = _contiguous(first)
    time.sleep(0.5)  # samples go on being recorded while we are away
    second = sample_frames(frames_of(url(f"from={have}"), until_samples=800, seconds=5))
    assert second[0]["start"] == have
    _contiguous(second, have)
    c.patch(f"/sessions/{sid}", json={"action": "stop"})


def test_status_frames_follow_the_samples_before_them(rig):
    c, sid, url = rig
    c.patch(f"/sessions/{sid}", json={"action": "run"})

    async def go():
        async with connect(url("from=0")) as ws:
            frames = []
            await asyncio.sleep(0.3)
            c.patch(f"/sessions/{sid}", json={"action": "stop"})
            while True:
                f = orjson.loads(await asyncio.wait_for(ws.recv(), 5))
                frames.append(f)
                if f["type"] == "status" and f["status"] == "stopped":
                    return frames

    frames = asyncio.run(go())
    end = _contiguous(sample_frames(frames))
    assert frames[-1]["samples"] == end == c.get(f"/sessions/{sid}").json()["samples"]


def test_column_subset_and_bad_columns(rig, frames_of):
    c, sid, url = rig
    c.patch(f"/sessions/{sid}", json={"action": "run"})
    every = frames_of(url("columns=t,omega"), until_samples=50)
    frames = sample_frames(every)
    assert frames and set(frames[0]["data"]) == {"t", "omega"} and frames[0]["columns"] == ["t", "omega"]
    # The status frame describes what this stream sends, not every column of the rig.
    status = next(f for f in every if f["type"] == "status")
    assert status["columns"] == ["t", "omega"] and status["units"] == {"t": "s", "omega": "rad/s"}

    async def refused(columns):
        async with connect(url("columns=" + columns)) as ws:
            try:
                await asyncio.wait_for(ws.recv(), 5)
            except ConnectionClosed as exc:
                return exc.rcvd.code, exc.rcvd.reason
    code, reason = asyncio.run(refused("t,warp_factor"))
    assert code == 4422 and reason == "unknown column(s) warp_factor; GET /api/v1/rigs lists this rig's"
    # Many bad names: the reason still fits a close frame (123 bytes) and says how many it left out.
    code, reason = asyncio.run(refused(",".join(f"not_a_column_{k}" for k in range(30))))
    assert code == 4422 and len(reason.encode()) <= 123, reason
    assert reason.startswith("unknown column(s) not_a_column_0") and "more)" in reason and "/rigs" in reason
    c.patch(f"/sessions/{sid}", json={"action": "stop"})


def test_deleting_a_session_ends_its_streams(sqlite_server):
    name, c = sqlite_server.user_client()
    sid = c.post("/sessions", json={"rig": "fractional", "run": True}).json()["id"]
    url = sqlite_server.stream_url(sid, sqlite_server.token(name))

    async def go():
        async with connect(url) as ws:
            await ws.recv()
            c.delete(f"/sessions/{sid}")
            last = None
            try:
                while True:
                    last = orjson.loads(await asyncio.wait_for(ws.recv(), 5))
            except ConnectionClosed as exc:
                return last, exc.rcvd.code
    last, code = asyncio.run(go())
    assert last["type"] == "status" and last["status"] == "deleted" and code == 1000
    c.close()


def test_slow_client_skips_ahead_with_a_visible_gap_and_slows_nobody(sqlite_server, wait_for):
    name, c = sqlite_server.user_client()
    fast = {"rig": "fractional", "run": True, "setup": {"rig": {"sample_period_s": 1e-4}}}
    sid = c.post("/sessions", json=fast).json()["id"]
    other = c.post("/sessions", json={"rig": "fractional", "run": True}).json()["id"]
    url = sqlite_server.stream_url(sid, sqlite_server.token(name))

    # A small receive window and no client-side queue: what the client does not read stays on the server.
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect(("127.0.0.1", int(sqlite_server.base_url.rsplit(":", 1)[1])))

    async def go():
        async with connect(url, sock=sock, max_queue=1, max_size=None, compression=None, close_timeout=1) as ws:
            await ws.recv()
            before = c.get(f"/sessions/{other}").json()["samples"]
            t0 = time.monotonic()
            # Not reading for longer than the kernel's socket buffers (≤ 4 MB here) take at 10 kHz.
            await asyncio.sleep(4.0)
            after = c.get(f"/sessions/{other}").json()["samples"]
            stalled = time.monotonic() - t0
            frames = []
            deadline = time.monotonic() + 3
            while time.monotonic() < deadline:
                f = orjson.loads(await ws.recv())
                if f["type"] == "samples":
                    f["lag_s"] = time.time() - f["due_s"]
                    frames.append(f)
                    if f["gap"] and len(frames) > 3:
                        break
            return frames, (after - before) * 1e-3 / stalled

    try:
        frames, rate = asyncio.run(go())
    finally:
        sock.close()
    gaps = [f["gap"] for f in frames if f["gap"]]
    assert gaps, "the stalled client was never skipped ahead"
    # Every skip is accounted for: the next frame starts exactly gap samples after the last one ended.
    for prev, f in zip(frames, frames[1:]):
        assert f["start"] == prev["start"] + len(prev["data"]["t"]) + f["gap"]
    # After the skip the client is near the newest data again.
    assert frames[-1]["lag_s"] < 1.0
    # The other rig held real time while this client stalled.
    assert rate > 0.9
    status = c.get(f"/sessions/{sid}").json()
    assert status["status"] == "running"
    wait_for(lambda: c.get(f"/sessions/{sid}").json()["watchers"] == 0)
    for s in (sid, other):
        c.delete(f"/sessions/{s}")
    c.close()
