"""Who sees what: a student never reaches another student's session; instructors watch their course."""

from __future__ import annotations

import asyncio

import pytest
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed


@pytest.fixture(scope="module")
def people(live_server):
    """Alice's session, and clients for Alice, Bob (same course), her instructor and another course's."""
    alice, a = live_server.user_client(name="alice")
    bob, b = live_server.user_client(name="bob")
    _, teacher = live_server.user_client(role="instructor", name="teach")
    _, stranger = live_server.user_client(role="instructor", course="c2", name="other")
    r = a.post("/sessions", json={"rig": "fractional", "name": "alice's rig", "run": True, "recording": True})
    assert r.status_code == 201, r.text
    sid = r.json()["id"]
    yield {"alice": a, "bob": b, "teacher": teacher, "stranger": stranger, "sid": sid, "live": live_server}
    a.patch(f"/sessions/{sid}", json={"action": "stop"})
    for c in (a, b, teacher, stranger):
        c.close()


def _ws_close_code(live, sid: str, token: str) -> int | str:
    async def go():
        async with connect(live.stream_url(sid, token)) as ws:
            try:
                return await asyncio.wait_for(ws.recv(), 5)
            except ConnectionClosed as exc:
                return exc.rcvd.code
    return asyncio.run(go())


def _token(client) -> str:
    return client.headers["Authorization"].split(" ", 1)[1]


@pytest.mark.parametrize("method,path,body", [
    ("GET", "/sessions/{sid}", None),
    ("PATCH", "/sessions/{sid}", {"setup": {"controller": {"pid": {"kp": 1.0}}}}),
    ("PATCH", "/sessions/{sid}", {"action": "stop"}),
    ("DELETE", "/sessions/{sid}", None),
    ("GET", "/sessions/{sid}/recording.csv", None),
    ("GET", "/sessions/{sid}/latest", None),
])
def test_another_student_gets_404_for_everything(people, method, path, body):
    r = people["bob"].request(method, path.format(sid=people["sid"]), json=body)
    assert r.status_code == 404, r.text
    assert r.json()["error"]["code"] == "not_found"
    # Exactly what an id that does not exist gets: nothing to learn by probing.
    r2 = people["bob"].request(method, path.format(sid="f" * 32), json=body)
    assert r2.status_code == 404 and r2.json()["error"]["code"] == r.json()["error"]["code"]


def test_another_student_cannot_stream(people):
    assert _ws_close_code(people["live"], people["sid"], _token(people["bob"])) == 4404
    assert _ws_close_code(people["live"], people["sid"], _token(people["stranger"])) == 4404


def test_list_shows_only_what_one_may_see(people):
    sid = people["sid"]
    assert sid in [s["id"] for s in people["alice"].get("/sessions").json()["data"]]
    assert sid not in [s["id"] for s in people["bob"].get("/sessions").json()["data"]]
    assert sid in [s["id"] for s in people["teacher"].get("/sessions").json()["data"]]
    assert sid not in [s["id"] for s in people["stranger"].get("/sessions").json()["data"]]


def test_instructor_of_the_course_may_watch_but_not_change(people):
    sid, teacher = people["sid"], people["teacher"]
    assert teacher.get(f"/sessions/{sid}").status_code == 200
    assert teacher.get(f"/sessions/{sid}/recording.csv").status_code == 200
    frame = _ws_close_code(people["live"], sid, _token(teacher))
    assert isinstance(frame, str) and '"status"' in frame
    for method, body in (("PATCH", {"action": "stop"}), ("DELETE", None)):
        r = teacher.request(method, f"/sessions/{sid}", json=body)
        assert r.status_code == 403 and r.json()["error"]["code"] == "forbidden"
    assert people["alice"].get(f"/sessions/{sid}").json()["status"] == "running"


def test_instructor_of_another_course_sees_nothing(people):
    sid = people["sid"]
    assert people["stranger"].get(f"/sessions/{sid}").status_code == 404
    assert people["stranger"].get(f"/sessions/{sid}/recording.csv").status_code == 404


def test_students_cannot_list_or_add_users(people):
    assert people["bob"].get("/users").status_code == 403
    r = people["bob"].post("/users", json={"username": "mallory", "password": "x" * 10})
    assert r.status_code == 403


def test_instructor_adds_a_student_to_the_course(people):
    teacher = people["teacher"]
    r = teacher.post("/users", json={"username": f"new-{people['sid'][:6]}", "password": "long-enough-1"})
    assert r.status_code == 201, r.text
    assert r.json()["course"] == "c1" and r.json()["role"] == "student"
    names = [u["username"] for u in teacher.get("/users").json()["data"]]
    assert r.json()["username"] in names
    again = teacher.post("/users", json={"username": r.json()["username"], "password": "long-enough-1"})
    assert again.status_code == 409 and again.json()["error"]["field"] == "username"
