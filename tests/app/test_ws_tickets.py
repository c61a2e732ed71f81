"""No bearer in any URL (issue 20, 5): a WebSocket takes a one-use ticket, and the log never holds a bearer.

Before, ``…/stream?tok%65n=<bearer>`` and ``?%74oken=`` opened the stream (Starlette decodes the key to
``token``) while the log filter, matching the raw text, left the whole bearer in the access log; ``?TOKEN=``
and ``?token%00=`` were refused but logged in full.
"""

from __future__ import annotations

import asyncio
import logging
import time

import pytest
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

TICKET_TTL_S = 1.0
SERVER_SETTINGS = {"ws_ticket_ttl_s": TICKET_TTL_S}
KEYS = ["token", "tok%65n", "%74oken", "TOKEN", "token%00", "access_token", "%2574oken"]


class _Lines(logging.Handler):
    """What the server's log gets, formatted as a log file would hold it."""

    def __init__(self):
        super().__init__(logging.DEBUG)
        self.lines: list[str] = []

    def emit(self, record):
        self.lines.append(record.getMessage())


@pytest.fixture
def server_log():
    """uvicorn's request and WebSocket lines (the test server runs at warning: INFO for this test)."""
    lines = _Lines()
    loggers = [logging.getLogger(n) for n in ("uvicorn.access", "uvicorn.error")]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.INFO)
        lg.addHandler(lines)
    yield lines.lines
    for lg, level in zip(loggers, levels):
        lg.removeHandler(lines)
        lg.setLevel(level)


@pytest.fixture
def student(sqlite_server):
    name, c = sqlite_server.user_client()
    sid = c.post("/sessions", json={"rig": "fractional"}).json()["id"]
    yield sqlite_server, c, c.headers["Authorization"].split(" ", 1)[1], sid
    c.delete(f"/sessions/{sid}")
    c.close()


async def _first(url: str, **kw) -> str | int:
    """The stream's first frame (it opened), or the close code it was refused with."""
    async with connect(url, **kw) as ws:
        try:
            return await asyncio.wait_for(ws.recv(), 5)
        except ConnectionClosed as exc:
            return exc.rcvd.code if exc.rcvd else -1


def test_a_bearer_in_the_url_opens_nothing_and_never_reaches_the_log(student, server_log):
    live, c, bearer, sid = student
    stream = f"{live.ws_api}/sessions/{sid}/stream"
    for key in KEYS:
        assert asyncio.run(_first(f"{stream}?from=0&{key}={bearer}")) == 4401, key
        assert c.get(f"/sessions/{sid}?{key}={bearer}").status_code == 200  # an HTTP URL is logged too
        with live.client() as anon:
            anon.get(f"/sessions/{sid}?{key}={bearer}")
    time.sleep(0.2)  # the last access line is written as its response goes out
    assert [ln for ln in server_log if "WebSocket" in ln], "the sockets were logged"
    leaked = [ln for ln in server_log if bearer in ln]
    assert not leaked, leaked
    # Still the same stream, with the bearer in a header (no URL) or a ticket.
    frame = asyncio.run(_first(stream, additional_headers={"Authorization": f"Bearer {bearer}"}))
    assert isinstance(frame, str) and '"type":"status"' in frame


def test_a_ticket_opens_one_stream_once(student, server_log):
    live, c, bearer, sid = student
    r = c.post("/auth/ws-ticket")
    assert r.status_code == 201 and r.json()["expires_in"] == TICKET_TTL_S, r.text
    ticket = r.json()["ticket"]
    url = f"{live.ws_api}/sessions/{sid}/stream?ticket={ticket}"
    frame = asyncio.run(_first(url))
    assert isinstance(frame, str) and '"type":"status"' in frame
    assert asyncio.run(_first(url)) == 4401, "a ticket is good for one socket"
    assert not [ln for ln in server_log if ticket in ln], "the ticket is masked in the log too"
    assert asyncio.run(_first(f"{live.ws_api}/sessions/{sid}/stream?ticket=forged")) == 4401


def test_two_sockets_racing_with_one_ticket_one_gets_in(student):
    live, c, _, sid = student
    url = f"{live.ws_api}/sessions/{sid}/stream?ticket={c.post('/auth/ws-ticket').json()['ticket']}"

    async def race():
        return await asyncio.gather(*(_first(url) for _ in range(4)))

    got = asyncio.run(race())
    assert sorted(isinstance(g, str) for g in got) == [False, False, False, True], got


def test_a_ticket_expires(student):
    live, c, _, sid = student
    ticket = c.post("/auth/ws-ticket").json()["ticket"]
    time.sleep(TICKET_TTL_S + 0.3)
    assert asyncio.run(_first(f"{live.ws_api}/sessions/{sid}/stream?ticket={ticket}")) == 4401


def test_a_ticket_needs_a_login(sqlite_server):
    with sqlite_server.client() as anon:
        r = anon.post("/auth/ws-ticket")
    assert r.status_code == 401 and r.json()["error"]["code"] == "not_authenticated"
