"""Ending a login closes its stream and view sockets with 4401 (issue 9, item 14).

Before: after logout both kept delivering (437 stream and 303 view frames in 10 s).
"""

from __future__ import annotations

import asyncio
import time

import httpx
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from app.viewer import SUBPROTOCOL


async def _read(ws, arrivals: list[float]) -> int | None:
    """Read until the socket closes, noting when each frame arrived; the close code."""
    try:
        while True:
            await ws.recv()
            arrivals.append(time.monotonic())
    except ConnectionClosed as exc:
        return exc.rcvd.code if exc.rcvd else None


def test_logout_closes_the_logins_stream_and_view_sockets_only(sqlite_server):
    live = sqlite_server
    name = live.add_user("leaver")
    ending, staying = live.token(name), live.token(name)
    with live.client() as c:
        sid = c.post("/sessions", json={"rig": "fractional", "run": True},
                     headers={"Authorization": f"Bearer {ending}"}).json()["id"]
    stream = f"{live.ws_api}/sessions/{sid}/stream"
    view = f"{live.base_url.replace('http://', 'ws://')}/sessions/{sid}/view"

    async def scenario() -> tuple[dict[str, int | None], dict[str, list[float]], float]:
        arrivals: dict[str, list[float]] = {"stream": [], "view": [], "other": []}
        async with connect(f"{stream}?ticket={live.ticket(ending)}", max_size=None) as s_end, \
                connect(stream, max_size=None, additional_headers={"Authorization": f"Bearer {staying}"}) as s_stay, \
                connect(view, subprotocols=[SUBPROTOCOL], max_size=None,
                        additional_headers={"Authorization": f"Bearer {ending}"}) as v_end:
            readers = {key: asyncio.create_task(_read(ws, arrivals[key]))
                       for key, ws in (("stream", s_end), ("view", v_end), ("other", s_stay))}
            deadline = time.monotonic() + 20
            while not all(arrivals.values()) and time.monotonic() < deadline:
                await asyncio.sleep(0.05)  # each socket is delivering before the logout
            assert all(arrivals.values()), {k: len(v) for k, v in arrivals.items()}
            async with httpx.AsyncClient(base_url=live.api) as c:
                r = await c.post("/auth/logout", headers={"Authorization": f"Bearer {ending}"})
                assert r.status_code == 204
            logged_out = time.monotonic()
            done, _ = await asyncio.wait([readers["stream"], readers["view"]], timeout=5)
            await asyncio.sleep(0.5)
            readers["other"].cancel()
            codes = {key: (task.result() if task in done else "still open") for key, task in readers.items()
                     if key != "other"}
            return codes, arrivals, logged_out

    codes, arrivals, logged_out = asyncio.run(scenario())
    assert codes == {"stream": 4401, "view": 4401}, codes
    # Nothing arrives on them after the logout's answer (a frame in flight at most; before: hundreds).
    assert len([t for t in arrivals["stream"] if t > logged_out + 0.1]) <= 1
    assert len([t for t in arrivals["view"] if t > logged_out + 0.1]) <= 2
    # The same student's other login keeps its stream.
    assert len([t for t in arrivals["other"] if t > logged_out + 0.1]) >= 5


def test_a_socket_checked_just_before_the_logout_is_refused_when_filed_after_it():
    """The handshake checks the login, then files the socket: a logout in between must still win."""
    import pytest

    from app.errors import NotAuthenticated
    from app.login_sockets import LoginSockets

    sockets = LoginSockets()
    assert asyncio.run(sockets.close_login("ended-login", "You logged out.")) == 0
    with pytest.raises(NotAuthenticated), sockets.track("ended-login", object()):  # type: ignore[arg-type]
        pass
    with sockets.track("live-login", object()):  # type: ignore[arg-type]
        assert sockets.count("live-login") == 1
    assert sockets.count("live-login") == 0
