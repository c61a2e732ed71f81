"""Logins: cookie with CSRF for the browser, bearer tokens for scripts; no login, no access."""

from __future__ import annotations

import asyncio
from collections.abc import Iterator
from contextlib import contextmanager

import httpx
import pytest
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed


@contextmanager
def _cookie_login(live, name: str) -> Iterator[tuple[httpx.Client, str]]:
    with live.client() as c:
        r = c.post("/auth/login", json={"username": name, "password": live.password})
        assert r.status_code == 200, r.text
        yield c, r.json()["csrf_token"]


def test_cookie_login_sets_httponly_session_and_readable_csrf_cookie(live_server):
    name = live_server.add_user("ann")
    with _cookie_login(live_server, name) as (c, _):
        r = c.post("/auth/login", json={"username": name, "password": live_server.password})
        set_cookies = r.headers.get_list("set-cookie")
        session = next(h for h in set_cookies if h.startswith("dynolab_session="))
        csrf_cookie = next(h for h in set_cookies if h.startswith("dynolab_csrf="))
        assert "httponly" in session.lower() and "samesite=lax" in session.lower()
        assert "httponly" not in csrf_cookie.lower() and "samesite=lax" in csrf_cookie.lower()
        me = c.get("/auth/me").json()
        assert me["username"] == name and me["role"] == "student" and me["course"] == "c1"
        assert set(me) == {"id", "username", "role", "course"}
        body = r.json()
        assert body["user"]["username"] == name and body["csrf_token"]


def test_state_change_by_cookie_needs_the_csrf_header(live_server):
    name = live_server.add_user("csrf")
    with _cookie_login(live_server, name) as (c, csrf):
        refused = c.post("/sessions", json={"rig": "fractional"})
        assert refused.status_code == 403
        assert refused.json()["error"]["code"] == "csrf"
        wrong = c.post("/sessions", json={"rig": "fractional"}, headers={"X-CSRF-Token": "forged"})
        assert wrong.status_code == 403 and wrong.json()["error"]["code"] == "csrf"
        ok = c.post("/sessions", json={"rig": "fractional"}, headers={"X-CSRF-Token": csrf})
        assert ok.status_code == 201, ok.text
        sid = ok.json()["id"]
        assert c.patch(f"/sessions/{sid}", json={"name": "x"}).json()["error"]["code"] == "csrf"
        assert c.delete(f"/sessions/{sid}").status_code == 403
        assert c.post("/auth/logout").status_code == 403
        # Reading needs no CSRF token.
        assert c.get(f"/sessions/{sid}").status_code == 200
        assert c.delete(f"/sessions/{sid}", headers={"X-CSRF-Token": csrf}).status_code == 204


def test_bearer_requests_need_no_csrf_token(live_server):
    name = live_server.add_user("bob")
    with live_server.client() as c:
        c.headers.update(live_server.bearer(name))
        r = c.post("/sessions", json={"rig": "fractional"})
        assert r.status_code == 201
        assert c.delete(f"/sessions/{r.json()['id']}").status_code == 204


@pytest.mark.parametrize("path", ["/auth/me", "/sessions", "/sessions/abc", "/sessions/abc/recording.csv",
                                  "/rigs", "/users"])
def test_no_login_no_access(live_server, path):
    with live_server.client() as c:
        r = c.get(path)
        assert r.status_code == 401
        assert r.json()["error"]["code"] == "not_authenticated"
        r = c.get(path, headers={"Authorization": "Bearer not-a-token"})
        assert r.status_code == 401
        r = c.get(path, headers={"Cookie": "dynolab_session=forged"})
        assert r.status_code == 401


def test_wrong_password_and_unknown_user_look_the_same(live_server):
    name = live_server.add_user("pw")
    with live_server.client() as c:
        a = c.post("/auth/login", json={"username": name, "password": "wrong-password"})
        b = c.post("/auth/login", json={"username": "nobody-at-all", "password": "wrong-password"})
        assert a.status_code == b.status_code == 401
        assert a.json() == b.json()
        t = c.post("/auth/token", data={"username": name, "password": "nope"})
        assert t.status_code == 401 and t.json()["error"]["code"] == "bad_credentials"


def test_login_must_be_json(live_server):
    name = live_server.add_user("form")
    with live_server.client() as c:
        r = c.post("/auth/login", content=f'{{"username": "{name}", "password": "{live_server.password}"}}',
                   headers={"Content-Type": "text/plain"})
        assert r.status_code == 415 and r.json()["error"]["code"] == "unsupported_media_type"
        # The case docs/api.md names: an HTML form's login.
        form = c.post("/auth/login", data={"username": name, "password": live_server.password})
        assert form.status_code == 415 and form.json()["error"]["field"] == "body"
        assert "dynolab_session" not in form.cookies


def test_logout_ends_the_login(live_server):
    name = live_server.add_user("out")
    with _cookie_login(live_server, name) as (c, csrf):
        assert c.post("/auth/logout", headers={"X-CSRF-Token": csrf}).status_code == 204
        assert c.get("/auth/me").status_code == 401
    headers = live_server.bearer(name)
    with live_server.client() as c:
        assert c.post("/auth/logout", headers=headers).status_code == 204
        assert c.get("/auth/me", headers=headers).status_code == 401


def test_websocket_without_login_is_closed_4401(live_server):
    name = live_server.add_user("ws")
    headers = live_server.bearer(name)
    with live_server.client() as c:
        sid = c.post("/sessions", json={"rig": "fractional"}, headers=headers).json()["id"]

    async def attempt(url: str, **kw) -> int:
        async with connect(url, **kw) as ws:
            try:
                await asyncio.wait_for(ws.recv(), 5)
            except ConnectionClosed as exc:
                return exc.rcvd.code if exc.rcvd else -1
        return 0

    url = f"{live_server.ws_api}/sessions/{sid}/stream"
    assert asyncio.run(attempt(url)) == 4401
    assert asyncio.run(attempt(url + "?token=forged")) == 4401
    assert asyncio.run(attempt(url, additional_headers={"Cookie": "dynolab_session=forged"})) == 4401


def test_cookie_websocket_from_another_site_is_refused(live_server):
    name = live_server.add_user("xs")
    with _cookie_login(live_server, name) as (c, csrf):
        sid = c.post("/sessions", json={"rig": "fractional"}, headers={"X-CSRF-Token": csrf}).json()["id"]
        cookie = f"dynolab_session={c.cookies.get('dynolab_session')}"
    url = f"{live_server.ws_api}/sessions/{sid}/stream"
    host = live_server.base_url.removeprefix("http://")

    async def first(origin: str):
        async with connect(url, additional_headers={"Cookie": cookie}, origin=origin) as ws:
            try:
                return await asyncio.wait_for(ws.recv(), 5)
            except ConnectionClosed as exc:
                return exc.rcvd.code

    assert asyncio.run(first("http://evil.example")) == 4403
    frame = asyncio.run(first(f"http://{host}"))
    assert isinstance(frame, str) and '"type":"status"' in frame


def test_tokens_in_websocket_urls_are_kept_out_of_the_log():
    import logging

    from app.logs import RedactTokens

    record = logging.LogRecord("uvicorn.error", logging.INFO, __file__, 1, '%s - "WebSocket %s" [accepted]',
                               ("127.0.0.1:5", "/api/v1/sessions/x/stream?from=3&token=s3cret"), None)
    RedactTokens().filter(record)
    assert "s3cret" not in record.getMessage() and "from=3&token=***" in record.getMessage()


def test_access_line_with_a_token_is_printed_redacted():
    """uvicorn's access formatter unpacks the record's arguments: the filter must keep their shape."""
    import io
    import logging
    import sys

    from uvicorn.logging import AccessFormatter

    from app.logs import RedactTokens

    out = io.StringIO()
    handler = logging.StreamHandler(out)
    handler.setFormatter(AccessFormatter('%(client_addr)s - "%(request_line)s" %(status_code)s', use_colors=False))
    logger = logging.getLogger(f"uvicorn.access.test{id(out)}")
    logger.propagate, logger.level = False, logging.INFO
    logger.addHandler(handler)
    logger.addFilter(RedactTokens())
    errors = io.StringIO()
    old_stderr, sys.stderr = sys.stderr, errors  # where logging reports "--- Logging error ---"
    try:
        logger.info('%s - "%s %s HTTP/%s" %d', "127.0.0.1:5", "GET", "/api/v1/x?token=s3cret&from=2", "1.1", 200)
    finally:
        sys.stderr = old_stderr
    line = out.getvalue()
    assert "Logging error" not in errors.getvalue(), errors.getvalue()
    assert line.strip() == '127.0.0.1:5 - "GET /api/v1/x?token=***&from=2 HTTP/1.1" 200 OK'
    assert "s3cret" not in line
