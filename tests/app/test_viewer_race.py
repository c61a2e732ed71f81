"""A browser that leaves while the viewer host is still starting (the first 3D
view after a server start) is not an error: no "Exception in ASGI
application", and what is logged has a reason.

Its own module, so its server's viewer host has not started yet.
"""

from __future__ import annotations

import asyncio
import logging
import time

import pytest
from websockets.asyncio.client import connect

from app.viewer import SUBPROTOCOL


class Records(logging.Handler):
    def __init__(self):
        super().__init__(logging.DEBUG)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(record)


@pytest.fixture
def logged():
    """Every record of uvicorn's error logger (it does not propagate to the root) and of app.viewer."""
    handler = Records()
    loggers = [logging.getLogger(n) for n in ("uvicorn.error", "app.viewer")]
    for lg in loggers:
        lg.addHandler(handler)
    yield handler.records
    for lg in loggers:
        lg.removeHandler(handler)


async def _leave_early(url: str, headers: dict[str, str]) -> None:
    # The handshake's answer waits for the view server: give up long before it comes.
    with pytest.raises(TimeoutError):
        async with connect(url, subprotocols=[SUBPROTOCOL], additional_headers=headers, open_timeout=0.05):
            pass


def test_a_browser_leaving_while_the_view_server_starts_raises_nothing(sqlite_server, logged):
    name, client = sqlite_server.user_client(name="leaver")
    sid = client.post("/sessions", json={"rig": "fractional"}).json()["id"]
    headers = {"Authorization": client.headers["Authorization"]}
    url = f"{sqlite_server.ws_api.removesuffix('/api/v1')}/sessions/{sid}/view"
    assert getattr(sqlite_server.app.state, "viewers", None) is None or sqlite_server.app.state.viewers.link is None
    asyncio.run(_leave_early(url, headers))
    # The host starts, the server opens, the handler finds its browser gone.
    hub_started = time.monotonic() + 30
    while time.monotonic() < hub_started:
        hub = getattr(sqlite_server.app.state, "viewers", None)
        if hub is not None and hub.get(sid) is not None and hub.get(sid).connections == 0:
            break
        time.sleep(0.05)
    else:
        raise AssertionError("the view server never opened, or its connection was never released")
    time.sleep(0.3)
    problems = [r for r in logged if r.levelno >= logging.ERROR or "Exception in ASGI" in r.getMessage()]
    assert not problems, [r.getMessage() for r in problems]
    for r in logged:
        if "lost its server" in r.getMessage() or "left" in r.getMessage():
            assert not r.getMessage().rstrip().endswith(":"), r.getMessage()
    client.delete(f"/sessions/{sid}")
    client.close()
