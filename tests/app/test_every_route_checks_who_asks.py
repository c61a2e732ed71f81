"""Every route and WebSocket the app serves asks who is calling. The HTTP
routes come from the app's own OpenAPI description, so a route added later
without a check fails here."""

from __future__ import annotations

import asyncio
import re

import httpx
import pytest
import websockets

#: Open by design: logging in.
PUBLIC = {"/api/v1/auth/login", "/api/v1/auth/token"}
#: Not in the OpenAPI description (pages and sockets), named here instead.
UNLISTED_HTTP = [("GET", "/sessions/{session_id}/view/")]
SOCKETS = ["/api/v1/sessions/{session_id}/stream", "/sessions/{session_id}/view"]


def _concrete(path: str) -> str:
    return re.sub(r"\{[^}]+\}", "0123456789abcdef", path)


def _http_routes(live):
    """Every (method, path) the API publishes, plus the pages it does not."""
    spec = httpx.get(live.base_url + "/openapi.json", timeout=20.0).json()
    routes = [(m.upper(), p) for p, ops in spec["paths"].items() for m in ops if p not in PUBLIC]
    return routes + UNLISTED_HTTP


def test_the_api_publishes_the_routes_the_issue_names(sqlite_server):
    seen = set(_http_routes(sqlite_server))
    for expected in [("POST", "/api/v1/sessions"), ("GET", "/api/v1/sessions"),
                     ("GET", "/api/v1/sessions/{session_id}"),
                     ("PATCH", "/api/v1/sessions/{session_id}"), ("DELETE", "/api/v1/sessions/{session_id}"),
                     ("GET", "/api/v1/sessions/{session_id}/recording.csv"),
                     ("GET", "/api/v1/labs"), ("GET", "/api/v1/labs/{lab_id}"), ("POST", "/api/v1/labs"),
                     ("PUT", "/api/v1/labs/{lab_id}"), ("POST", "/api/v1/labs/{lab_id}/publish"),
                     ("POST", "/api/v1/labs/{lab_id}/regrade"),
                     ("POST", "/api/v1/labs/{lab_id}/tasks/{task_id}/submissions"),
                     ("GET", "/api/v1/submissions/{submission_id}"),
                     ("POST", "/api/v1/submissions/{submission_id}/override"),
                     ("POST", "/api/v1/submissions/{submission_id}/regrade"),
                     ("POST", "/api/v1/courses/{course}/labs/{lab_id}/tasks/{task_id}/regrade"),
                     ("GET", "/api/v1/courses/{course}/gradebook"),
                     ("GET", "/api/v1/courses/{course}/students/{username}/submissions")]:
        assert expected in seen


def test_without_a_login_every_http_route_answers_401_in_the_envelope(sqlite_server):
    checked = 0
    with httpx.Client(base_url=sqlite_server.base_url, timeout=20.0) as anon:
        for method, path in _http_routes(sqlite_server):
            r = anon.request(method, _concrete(path), json={})
            assert r.status_code == 401, (method, path, r.status_code, r.text[:200])
            if path.startswith("/api/"):
                assert r.json()["error"]["code"] == "not_authenticated", (method, path)
            checked += 1
    assert checked >= 10


def test_without_a_login_every_websocket_is_closed_4401(sqlite_server):
    base = sqlite_server.base_url.replace("http://", "ws://", 1)
    paths = SOCKETS

    async def close_code(path: str) -> int:
        async with websockets.connect(base + _concrete(path), subprotocols=["viser-v1.1.1"],
                                      open_timeout=10) as ws:
            with pytest.raises(websockets.ConnectionClosed) as closed:
                await asyncio.wait_for(ws.recv(), 10)
            return closed.value.rcvd.code

    for path in paths:
        assert asyncio.run(close_code(path)) == 4401, path
