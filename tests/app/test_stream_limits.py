"""WebSockets per user (issue 9, item 3): caps per user and per session, no
large incoming messages, and a client that never reads is dropped soon with
little of the server's memory tied up meanwhile."""

from __future__ import annotations

import asyncio
import base64
import os
import socket
import subprocess
import time

import pytest
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from app.viewer import SUBPROTOCOL

STALL_S = 1.5
SEND_BUFFER = 65536
SERVER_SETTINGS = {"max_streams_per_user": 4, "max_streams_per_session": 3, "max_live_per_student": 4,
                   "ws_stall_timeout_s": STALL_S, "ws_send_buffer_bytes": SEND_BUFFER,
                   "ws_max_message_bytes": 65536}


@pytest.fixture
def student(sqlite_server):
    name, c = sqlite_server.user_client()
    yield sqlite_server, name, c
    for s in c.get("/sessions").json()["data"]:
        c.delete(f"/sessions/{s['id']}")
    c.close()


def _url(server, name: str, sid: str) -> str:
    return server.stream_url(sid, server.token(name))


async def _closed_with(ws) -> tuple[int, str]:
    try:
        while True:
            await asyncio.wait_for(ws.recv(), 5)
    except ConnectionClosed as exc:
        assert exc.rcvd is not None, "closed without a close frame"
        return exc.rcvd.code, exc.rcvd.reason


def test_the_next_stream_of_a_session_and_of_a_user_is_refused_with_4429(student, wait_for):
    server, name, c = student
    a, b, d = (c.post("/sessions", json={"rig": "fractional"}).json()["id"] for _ in range(3))

    async def go():
        async with connect(_url(server, name, a)) as s1, connect(_url(server, name, a)) as s2, \
                connect(_url(server, name, a)) as s3:
            for ws in (s1, s2, s3):
                assert (await ws.recv())  # the status frame: accepted
            async with connect(_url(server, name, a)) as extra:
                per_session = await _closed_with(extra)
            async with connect(_url(server, name, b)) as s4:
                await s4.recv()
                async with connect(_url(server, name, d)) as extra:
                    per_user = await _closed_with(extra)
        # All closed: the places are free again.
        async with connect(_url(server, name, a)) as again:
            status = await again.recv()
        return per_session, per_user, status

    per_session, per_user, status = asyncio.run(go())
    assert per_session[0] == 4429 and "session" in per_session[1] and len(per_session[1].encode()) <= 123
    assert per_user[0] == 4429 and "user" in per_user[1] and len(per_user[1].encode()) <= 123
    assert '"status"' in status
    live = server.app.state.live
    wait_for(lambda: live.sockets.open_by(live.get(a).owner_id) == 0, timeout=5)


def test_a_large_incoming_message_closes_the_stream_and_the_view_with_1009(student):
    server, name, c = student
    sid = c.post("/sessions", json={"rig": "fractional"}).json()["id"]
    ticket = server.ticket(server.token(name))
    view = f"{server.base_url.replace('http', 'ws', 1)}/sessions/{sid}/view?ticket={ticket}"

    async def go(url, **kw):
        async with connect(url, max_size=None, **kw) as ws:
            if not kw:
                await ws.recv()
            try:
                await ws.send(b"x" * (8 * 1024 * 1024))
            except ConnectionClosed as exc:  # refused while it was still being sent
                return exc.rcvd.code, exc.rcvd.reason
            return await _closed_with(ws)

    assert asyncio.run(go(_url(server, name, sid)))[0] == 1009
    assert asyncio.run(go(view, subprotocols=[SUBPROTOCOL]))[0] == 1009
    assert c.get(f"/sessions/{sid}").status_code == 200  # the server goes on


def _raw_ws(port: int, path: str) -> socket.socket:
    """A WebSocket handshake by hand on a socket that will never be read again."""
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect(("127.0.0.1", port))
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall((f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
                  f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n").encode())
    head = b""
    while b"\r\n\r\n" not in head:
        head += sock.recv(1)
    assert head.startswith(b"HTTP/1.1 101"), head
    return sock


def _server_send_queues(port: int) -> dict[int, int]:
    """Send-Q of the server's side of each established connection, by client port (from ``ss``)."""
    out = subprocess.run(["ss", "-tnH", "state", "established", f"( sport = :{port} )"],
                         capture_output=True, text=True, check=True).stdout
    queues = {}
    for line in out.splitlines():
        fields = line.split()
        queues[int(fields[3].rsplit(":", 1)[1])] = int(fields[1])
    return queues


def test_a_client_that_never_reads_is_dropped_soon_and_holds_little(student):
    server, name, c = student
    port = int(server.base_url.rsplit(":", 1)[1])
    # 10 kHz: ~1 MB/s of frames, far more than the buffers hold.
    fast = {"rig": "fractional", "run": True, "setup": {"rig": {"sample_period_s": 1e-4}}}
    sids = [c.post("/sessions", json=fast).json()["id"]
            for _ in range(2)]
    token = server.token(name)  # one login, before: the clients must all start stalling together
    tickets = [server.ticket(token) for _ in range(2 * len(sids))]
    socks = [_raw_ws(port, f"/api/v1/sessions/{sid}/stream?ticket={tickets.pop()}") for sid in sids for _ in range(2)]
    mine = {s.getsockname()[1] for s in socks}
    live = server.app.state.live
    try:
        time.sleep(STALL_S * 0.6)  # the buffers are full by now, the sends are waiting
        queued = {p: q for p, q in _server_send_queues(port).items() if p in mine}
        assert len(queued) == len(socks)
        # Fixed send buffer (the kernel doubles the figure it is given), not the ~4 MB autotuning allows.
        assert max(queued.values()) <= 2 * SEND_BUFFER + 65536, queued
        assert sum(live.get(sid).subscribers for sid in sids) == len(socks)
        t0 = time.monotonic()
        while time.monotonic() - t0 < STALL_S + 5 and sum(live.get(sid).subscribers for sid in sids):
            time.sleep(0.05)
        dropped_after = time.monotonic() - t0
        assert sum(live.get(sid).subscribers for sid in sids) == 0, "never-reading clients still held"
        assert dropped_after <= STALL_S + 3
        assert not mine & set(_server_send_queues(port))  # their buffers are gone with them
        # The rigs ran on and the server answers.
        assert c.get(f"/sessions/{sids[0]}").json()["status"] == "running"
    finally:
        for s in socks:
            s.close()
