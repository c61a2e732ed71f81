"""Idle rigs stop by themselves; a watched one does not."""

from __future__ import annotations

import asyncio
import time

from websockets.asyncio.client import connect

SERVER_SETTINGS = {"idle_timeout_s": 1.0}


def _status(client, sid: str) -> dict:
    # The list does not count as using a session (a GET of the session itself does).
    return next(s for s in client.get("/sessions").json()["data"] if s["id"] == sid)


def test_idle_rig_stops_and_keeps_its_data_while_a_watched_one_runs_on(sqlite_server, wait_for):
    name, c = sqlite_server.user_client()
    idle = c.post("/sessions", json={"rig": "fractional", "run": True, "recording": True}).json()["id"]
    watched = c.post("/sessions", json={"rig": "fractional", "run": True, "recording": True}).json()["id"]
    token = sqlite_server.token(name)

    async def watch_for(seconds: float) -> None:
        async with connect(sqlite_server.stream_url(watched, token)) as ws:
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                await asyncio.wait_for(ws.recv(), 2)

    asyncio.run(watch_for(3.0))
    stopped = _status(c, idle)
    assert stopped["status"] == "stopped" and "nobody watching" in stopped["message"]
    assert stopped["samples"] >= 900
    assert _status(c, watched)["status"] == "running"
    # The recording stays whole after an idle stop.
    rows = [ln for ln in c.get(f"/sessions/{idle}/recording.csv").text.splitlines() if not ln.startswith("#")]
    assert len(rows) == stopped["samples"] + 1
    for sid in (idle, watched):
        c.delete(f"/sessions/{sid}")
    c.close()
