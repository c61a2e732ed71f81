"""Limits and uniqueness hold under concurrency (issue 9, items 4 and 5), on SQLite and PostgreSQL.

Before: 100–250 concurrent creates by one student left 26–29 sessions against
a limit of 20; a create with ``run: true`` answering 409 still made the
session; concurrent ``POST /users`` with one name gave 500; an instructor could
run every slot of the server.
"""

from __future__ import annotations

import asyncio
import json
import uuid

import httpx

SERVER_SETTINGS = {"max_live_per_instructor": 2, "max_sessions_per_student": 20, "max_live_per_student": 2}


async def _burst(live, headers: dict[str, str], n: int, method: str, path: str, body: dict) -> list[httpx.Response]:
    limits = httpx.Limits(max_connections=n, max_keepalive_connections=n)
    async with httpx.AsyncClient(base_url=live.api, headers=headers, timeout=60.0, limits=limits) as c:
        return await asyncio.gather(*(c.request(method, path, json=body) for _ in range(n)))


def _codes(responses: list[httpx.Response]) -> dict[int, int]:
    out: dict[int, int] = {}
    for r in responses:
        out[r.status_code] = out.get(r.status_code, 0) + 1
    return out


def test_concurrent_creates_stop_at_the_session_limit(live_server):
    name = live_server.add_user("burst")
    headers = live_server.bearer(name)
    responses = asyncio.run(_burst(live_server, headers, 100, "POST", "/sessions", {"rig": "fractional"}))
    codes = _codes(responses)
    refused = {r.json()["error"]["message"] for r in responses if r.status_code == 409}
    assert codes == {201: 20, 409: 80}, (codes, refused)
    assert all(r.json()["error"]["code"] == "limit" for r in responses if r.status_code == 409)
    with live_server.client() as c:
        listed = c.get("/sessions", headers=headers).json()
    assert listed["count"] == 20
    # And the limit is the same after a restart: the database holds exactly those 20.
    with live_server.app.state.db.session() as s:
        from sqlalchemy import func, select

        from app.models import SessionRecord, User
        uid = s.scalar(select(User.id).where(User.username == name))
        assert s.scalar(select(func.count()).select_from(SessionRecord).where(SessionRecord.owner_id == uid)) == 20


def test_a_refused_run_on_create_leaves_no_session(live_server):
    name = live_server.add_user("runner")
    headers = live_server.bearer(name)
    responses = asyncio.run(_burst(live_server, headers, 12, "POST", "/sessions", {"rig": "fractional", "run": True}))
    codes = _codes(responses)
    assert codes == {201: 2, 409: 10}, codes
    with live_server.client() as c:
        listed = c.get("/sessions", headers=headers).json()
        assert listed["count"] == 2 and all(s["status"] == "running" for s in listed["data"])
        # One more, sequentially: 409, and still two sessions.
        again = c.post("/sessions", json={"rig": "fractional", "run": True}, headers=headers)
        assert again.status_code == 409 and again.json()["error"]["field"] == "action"
        assert c.get("/sessions", headers=headers).json()["count"] == 2
        # Nor a recording left on disk by the refused ones.
        headers_on_disk = [json.loads(p.read_text()) for p in live_server.settings.recordings_dir.glob("*/header.json")]
        assert sorted(h["session"] for h in headers_on_disk if h["owner"] == name) == sorted(
            s["id"] for s in listed["data"])
        for s in listed["data"]:
            assert c.delete(f"/sessions/{s['id']}", headers=headers).status_code == 204


def test_concurrent_adds_of_one_user_name_are_one_201_and_the_rest_409(live_server):
    teacher = live_server.add_user("teach", role="instructor")
    headers = live_server.bearer(teacher)
    new = f"twin-{uuid.uuid4().hex[:6]}"
    body = {"username": new, "password": "password-123"}
    codes = _codes(asyncio.run(_burst(live_server, headers, 20, "POST", "/users", body)))
    assert codes == {201: 1, 409: 19}, codes


def test_an_instructor_runs_at_most_the_instructor_cap(live_server):
    teacher = live_server.add_user("capped", role="instructor")
    headers = live_server.bearer(teacher)
    with live_server.client() as c:
        ids = [c.post("/sessions", json={"rig": "fractional"}, headers=headers).json()["id"] for _ in range(3)]
        assert [c.patch(f"/sessions/{sid}", json={"action": "run"}, headers=headers).status_code
                for sid in ids] == [200, 200, 409]
        refused = c.patch(f"/sessions/{ids[2]}", json={"action": "run"}, headers=headers).json()["error"]
        assert "an instructor may run 2 at once" in refused["message"]
        for sid in ids:
            c.delete(f"/sessions/{sid}", headers=headers)
