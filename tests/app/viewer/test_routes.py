"""The 3D view through the app: same login and owner check as the API, the
viser socket relayed with its exact subprotocol, and no share tunnel.

Security: a student cannot open another student's view page (404, as for an
unknown id) or its socket (closed 4404); without a login, 401 / 4401.
"""

from __future__ import annotations

import asyncio
import time

import httpx
import msgspec
import pytest
import zstandard
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed, InvalidStatus

from app.viewer import SUBPROTOCOL


def wait_for(predicate, timeout_s: float = 10.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    raise AssertionError("condition not met in time")


def decode(frame: bytes) -> list[dict]:
    """One viser server→client frame: 8-byte sizes, zstd msgpack, raw buffers."""
    size = int.from_bytes(frame[:8], "little")
    compressed = int.from_bytes(frame[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(frame[16:16 + compressed], max_output_size=size)
    return msgspec.msgpack.decode(inner)["messages"]


@pytest.fixture(scope="module")
def server(sqlite_server):
    return sqlite_server


def auth(client: httpx.Client) -> dict[str, str]:
    """Only the bearer header: httpx's defaults (Connection: keep-alive) would spoil an upgrade."""
    return {"Authorization": client.headers["Authorization"]}


@pytest.fixture(scope="module")
def alice(server):
    name, client = server.user_client(name="alice")
    yield name, client
    client.close()


@pytest.fixture(scope="module")
def session_id(alice):
    r = alice[1].post("/sessions", json={"rig": "fractional", "run": True})
    assert r.status_code == 201, r.text
    return r.json()["id"]


def view_url(server, session_id: str, *, ws: bool = False) -> str:
    base = server.base_url.replace("http://", "ws://") if ws else server.base_url
    return f"{base}/sessions/{session_id}/view" + ("" if ws else "/")


async def _close_code(url: str, **kwargs) -> int:
    async with connect(url, **kwargs) as ws:
        with pytest.raises(ConnectionClosed) as closed:
            while True:
                await asyncio.wait_for(ws.recv(), timeout=10)
    return closed.value.rcvd.code


def close_code(url: str, **kwargs) -> int:
    return asyncio.run(_close_code(url, **kwargs))


def test_owner_gets_the_viser_page(server, alice, session_id):
    r = httpx.get(view_url(server, session_id), headers=auth(alice[1]))
    assert r.status_code == 200
    assert r.headers["content-type"].startswith("text/html")
    assert "connect-src 'self'" in r.headers["content-security-policy"]
    assert len(r.content) > 100_000  # the self-contained client


def test_view_without_trailing_slash_redirects(server, alice, session_id):
    r = httpx.get(view_url(server, session_id).rstrip("/"), headers=auth(alice[1]))
    assert r.status_code == 307 and r.headers["location"].endswith("/view/")


def test_no_login_no_page_no_socket(server, session_id):
    r = httpx.get(view_url(server, session_id))
    assert r.status_code == 401
    assert r.json()["error"]["code"] == "not_authenticated"
    assert close_code(view_url(server, session_id, ws=True), subprotocols=[SUBPROTOCOL]) == 4401


def test_another_student_cannot_view(server, session_id):
    _, bob = server.user_client(name="bob")
    with bob:
        r = httpx.get(view_url(server, session_id), headers=auth(bob))
        assert r.status_code == 404
        assert r.json()["error"]["code"] == "not_found"
        code = close_code(view_url(server, session_id, ws=True), subprotocols=[SUBPROTOCOL],
                          additional_headers=auth(bob))
        assert code == 4404


def test_unknown_session_is_404(server, alice):
    r = httpx.get(view_url(server, "nope"), headers=auth(alice[1]))
    assert r.status_code == 404


async def _first_frames(url: str, headers, n: int = 3) -> list[dict]:
    messages: list[dict] = []
    async with connect(url, subprotocols=[SUBPROTOCOL], additional_headers=headers, max_size=None) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        for _ in range(n):
            messages += decode(await asyncio.wait_for(ws.recv(), timeout=10))
    return messages


def test_owner_socket_relays_the_scene(server, alice, session_id):
    messages = asyncio.run(_first_frames(view_url(server, session_id, ws=True), auth(alice[1])))
    names = {m.get("name") for m in messages}
    assert {"/rig/shaft", "/rig/brake", "/rig/brake/housing", "/rig/loadcell"} <= names


def test_wrong_subprotocol_is_refused(server, alice, session_id):
    url = view_url(server, session_id, ws=True)
    assert close_code(url, subprotocols=["viser-v0.0.1"], additional_headers=auth(alice[1])) == 4422
    assert close_code(url, additional_headers=auth(alice[1])) == 4422


def test_shaft_pose_follows_the_running_rig(server, alice, session_id):
    async def poses() -> list[list[float]]:
        seen = []
        url = view_url(server, session_id, ws=True)
        async with connect(url, subprotocols=[SUBPROTOCOL], additional_headers=auth(alice[1]),
                           max_size=None) as ws:
            deadline = time.monotonic() + 10
            while len(seen) < 3 and time.monotonic() < deadline:
                for m in decode(await asyncio.wait_for(ws.recv(), timeout=10)):
                    if m.get("type") == "SetOrientationMessage" and m.get("name") == "/rig/shaft":
                        seen.append(m["wxyz"])
        return seen

    seen = asyncio.run(poses())
    assert len(seen) >= 3 and seen[0] != seen[-1]


def test_share_url_request_through_the_relay_opens_no_tunnel(server, alice, session_id):
    async def ask() -> None:
        url = view_url(server, session_id, ws=True)
        async with connect(url, subprotocols=[SUBPROTOCOL], additional_headers=auth(alice[1]),
                           max_size=None) as ws:
            await asyncio.wait_for(ws.recv(), timeout=10)
            await ws.send(msgspec.msgpack.encode({"type": "ShareUrlRequest"}))
            await asyncio.sleep(0.5)

    hub = server.app.state.viewers
    before = hub.info(session_id)["share_requests"] if hub.get(session_id) else 0
    asyncio.run(ask())
    assert wait_for(lambda: hub.info(session_id)["share_requests"] == before + 1)
    assert hub.info(session_id)["tunnel_open"] is False


def test_every_view_server_binds_localhost_only(server, alice, session_id):
    asyncio.run(_first_frames(view_url(server, session_id, ws=True), auth(alice[1]), n=1))
    assert server.app.state.viewers.info(session_id)["host"] == "127.0.0.1"


def test_the_view_server_refuses_a_direct_connection_while_the_relay_works(server, alice, session_id):
    """Any local user can reach 127.0.0.1: the viser port must give them neither the page nor the poses."""
    async def through_relay_and_direct() -> tuple[list[dict], int, int]:
        url = view_url(server, session_id, ws=True)
        async with connect(url, subprotocols=[SUBPROTOCOL], additional_headers=auth(alice[1]), max_size=None) as ws:
            first = decode(await asyncio.wait_for(ws.recv(), timeout=10))
            port = server.app.state.viewers.get(session_id).port
            page = httpx.get(f"http://127.0.0.1:{port}/", timeout=5).status_code
            with pytest.raises(InvalidStatus) as refused:
                async with connect(f"ws://127.0.0.1:{port}/", subprotocols=[SUBPROTOCOL], open_timeout=5):
                    pass
            return first, page, refused.value.response.status_code

    first, page, socket_status = asyncio.run(through_relay_and_direct())
    assert first  # the owner's relayed view works
    assert page == 403 and socket_status == 403


def test_deleting_the_session_stops_its_view_server(server, alice):
    r = alice[1].post("/sessions", json={"rig": "fractional"})
    sid = r.json()["id"]
    asyncio.run(_first_frames(view_url(server, sid, ws=True), auth(alice[1]), n=1))
    viewer = server.app.state.viewers.get(sid)
    assert viewer is not None
    assert alice[1].delete(f"/sessions/{sid}").status_code == 204
    wait_for(lambda: server.app.state.viewers.get(sid) is None)
    wait_for(lambda: server.app.state.viewers.info(sid)["port"] is None)


def test_a_crashed_viewer_host_closes_the_relay_with_a_reason_and_restarts(server, alice, session_id):
    import os
    import signal

    async def crash() -> tuple[int, str]:
        url = view_url(server, session_id, ws=True)
        async with connect(url, subprotocols=[SUBPROTOCOL], additional_headers=auth(alice[1]),
                           max_size=None) as ws:
            await asyncio.wait_for(ws.recv(), timeout=10)
            os.kill(server.app.state.viewers.link.pid, signal.SIGKILL)
            with pytest.raises(ConnectionClosed) as closed:
                while True:
                    await asyncio.wait_for(ws.recv(), timeout=10)
        return closed.value.rcvd.code, closed.value.rcvd.reason

    code, reason = asyncio.run(crash())
    assert code == 1011 and "reload" in reason
    # The next viewer gets a new host and the scene.
    messages = asyncio.run(_first_frames(view_url(server, session_id, ws=True), auth(alice[1]), n=1))
    assert any(m.get("name") == "/rig/shaft" for m in messages)



def test_page_hides_viser_panel_only_when_embedded(server, alice, session_id):
    page = httpx.get(view_url(server, session_id), headers=auth(alice[1])).text
    assert page.count('id="dynolab-embed"') == 1
    assert "window.top !== window.self" in page
