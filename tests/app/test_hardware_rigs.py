"""Registered hardware rigs and their booking queue, over real HTTP: who may do what, the slot grid,
and one owner per slot however the requests race."""

from __future__ import annotations

import os
import socket
import tempfile
import threading
from datetime import UTC, datetime, timedelta
from pathlib import Path

import pytest

SLOT_S = 1800.0
# Port 1 and the kernel's choice of a port nobody listens on (the unplugged board): loopback sockets this
# module registers; tests/app/test_rig_addresses.py is where the list itself is tested.
SERVER_SETTINGS = {"rig_allowed_addresses": ["127.0.0.1:1", "127.0.0.1:1024-65535"]}


def _course_on(server, prefix: str):
    """An instructor and two students of one course (a course of its own, so other modules' users stay out)."""
    name = f"{prefix}-{id(server) % 10000}"
    teacher_name, teacher = server.user_client("instructor", name, "teach")
    students = [server.user_client("student", name, f"s{i}") for i in range(2)]
    yield teacher_name, teacher, students
    teacher.close()
    for _, c in students:
        c.close()


@pytest.fixture(scope="module")
def course(sqlite_server):
    yield from _course_on(sqlite_server, "hw")


@pytest.fixture(scope="module")
def any_course(live_server):
    """The same on SQLite and on PostgreSQL: where the races are decided."""
    yield from _course_on(live_server, "hwr")


def _now_slot() -> datetime:
    now = datetime.now(UTC).timestamp()
    return datetime.fromtimestamp(now - now % SLOT_S, UTC)


def _register(teacher, name: str, address: str = "socket://127.0.0.1:1") -> dict:
    r = teacher.post("/hardware", json={"name": name, "address": address})
    assert r.status_code == 201, r.text
    return r.json()


def test_only_the_course_instructor_registers_and_students_never_see_the_address(sqlite_server, course):
    _, teacher, students = course
    (_, student), _ = students
    rig = _register(teacher, "Bench A", "/dev/ttyUSB0")
    assert rig["address"] == "/dev/ttyUSB0" and rig["kind"] == "fractional" and rig["in_use"] is False
    r = student.post("/hardware", json={"name": "mine", "address": "/dev/ttyUSB1"})
    assert r.status_code == 403 and r.json()["error"]["code"] == "forbidden"
    mine = next(x for x in student.get("/hardware").json()["data"] if x["id"] == rig["id"])
    assert mine["address"] is None and mine["link"] is None and mine["slot_s"] == SLOT_S
    # Another course's instructor cannot see it, nor tell it from a rig that does not exist.
    _, other = sqlite_server.user_client("instructor", "elsewhere", "t2")
    assert other.get(f"/hardware/{rig['id']}").status_code == 404
    assert other.delete(f"/hardware/{rig['id']}").status_code == 404
    assert all(x["id"] != rig["id"] for x in other.get("/hardware").json()["data"])
    other.close()
    assert student.delete(f"/hardware/{rig['id']}").status_code == 403
    assert teacher.delete(f"/hardware/{rig['id']}").status_code == 204
    assert teacher.get(f"/hardware/{rig['id']}").status_code == 404


@pytest.mark.parametrize("address", ["socket://10.0.0.5:4000", "rfc2217://host:1", "/etc/passwd/../x",
                                     "tcp://127.0.0.1:80", "/dev/../etc/shadow"])
def test_an_address_elsewhere_on_the_network_or_not_a_port_is_refused(course, address):
    _, teacher, _ = course
    r = teacher.post("/hardware", json={"name": "bad", "address": address})
    assert r.status_code == 422 and r.json()["error"]["field"] == "address", r.text


def test_names_are_one_per_course(course):
    _, teacher, _ = course
    rig = _register(teacher, "Twin")
    r = teacher.post("/hardware", json={"name": "Twin", "address": "/dev/ttyACM0"})
    assert r.status_code == 409 and r.json()["error"]["field"] == "name"
    teacher.delete(f"/hardware/{rig['id']}")


def test_two_students_racing_for_one_slot_one_gets_it(any_course):
    """Ten slots, each raced by both students at once over real HTTP: every slot has exactly one owner."""
    _, teacher, students = any_course
    rig = _register(teacher, "Race")
    first = _now_slot() + timedelta(hours=2)
    wins = {0: 0, 1: 0}
    for k in range(10):
        start = (first + timedelta(seconds=k * SLOT_S)).isoformat()
        barrier = threading.Barrier(2)
        answers: list = [None, None]

        def book(i: int, start: str = start, barrier: threading.Barrier = barrier, answers: list = answers) -> None:
            barrier.wait()
            answers[i] = students[i][1].post(f"/hardware/{rig['id']}/bookings", json={"starts_at": start})

        threads = [threading.Thread(target=book, args=(i,)) for i in range(2)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        codes = sorted(a.status_code for a in answers)
        assert codes == [201, 409], [a.text for a in answers]
        loser = next(a for a in answers if a.status_code == 409).json()["error"]
        assert loser["field"] == "starts_at" and "already booked" in loser["message"]
        winner = next(i for i, a in enumerate(answers) if a.status_code == 201)
        wins[winner] += 1
        # The winner holds it: cancel so the per-student limit (2) does not decide the next race.
        booking = answers[winner].json()
        assert booking["mine"] and booking["user"] == students[winner][0]
        assert students[winner][1].delete(f"/hardware/{rig['id']}/bookings/{booking['id']}").status_code == 204
    assert wins[0] + wins[1] == 10
    teacher.delete(f"/hardware/{rig['id']}")


def test_slots_show_free_booked_and_yours_and_only_the_instructor_sees_who(course):
    teacher_name, teacher, students = course
    (alice_name, alice), (_, bob) = students
    rig = _register(teacher, "Slots")
    url = f"/hardware/{rig['id']}"
    later = _now_slot() + timedelta(hours=1)
    b = alice.post(f"{url}/bookings", json={"starts_at": later.isoformat()}).json()
    slots = bob.get(f"{url}/slots", params={"hours": 3}).json()
    assert slots["count"] == 6 and slots["slot_s"] == SLOT_S
    assert datetime.fromisoformat(slots["data"][0]["starts_at"]) == _now_slot()
    for s in slots["data"]:
        span = datetime.fromisoformat(s["ends_at"]) - datetime.fromisoformat(s["starts_at"])
        assert span == timedelta(seconds=SLOT_S)
    hit = next(s for s in slots["data"] if datetime.fromisoformat(s["starts_at"]) == later)
    assert hit == {"starts_at": hit["starts_at"], "ends_at": hit["ends_at"], "status": "booked", "booking": None,
                   "user": None}
    assert next(s for s in alice.get(f"{url}/slots").json()["data"]
                if datetime.fromisoformat(s["starts_at"]) == later)["status"] == "yours"
    seen = next(s for s in teacher.get(f"{url}/slots").json()["data"]
                if datetime.fromisoformat(s["starts_at"]) == later)
    assert seen["user"] == alice_name and seen["booking"] == b["id"]
    # Bob may not cancel Alice's; she may.
    assert bob.delete(f"{url}/bookings/{b['id']}").status_code == 403
    assert alice.delete(f"{url}/bookings/{b['id']}").status_code == 204
    teacher.delete(url)


def test_bad_slots_are_refused_naming_the_field(course):
    _, teacher, students = course
    (_, alice), _ = students
    rig = _register(teacher, "Rules")
    url = f"/hardware/{rig['id']}/bookings"
    off_grid = _now_slot() + timedelta(hours=1, minutes=7)
    past = _now_slot() - timedelta(hours=1)
    far = _now_slot() + timedelta(days=30)
    for start in (off_grid, past, far):
        r = alice.post(url, json={"starts_at": start.isoformat()})
        assert r.status_code == 422 and r.json()["error"]["field"] == "starts_at", r.text
    # Two slots at once at most for a student.
    for k in (1, 2):
        assert alice.post(url, json={"starts_at": (_now_slot() + timedelta(hours=k)).isoformat()}).status_code == 201
    r = alice.post(url, json={"starts_at": (_now_slot() + timedelta(hours=3)).isoformat()})
    assert r.status_code == 409 and r.json()["error"]["code"] == "limit"
    # A student may not book for someone else.
    r = alice.post(url, json={"starts_at": (_now_slot() + timedelta(hours=4)).isoformat(), "student": "x"})
    assert r.status_code == 403
    teacher.delete(f"/hardware/{rig['id']}")


def test_instructor_books_for_a_student_and_pre_empts_the_current_slot(course):
    _, teacher, students = course
    (alice_name, alice), (bob_name, bob) = students
    rig = _register(teacher, "Preempt")
    url = f"/hardware/{rig['id']}"
    now_slot = _now_slot().isoformat()
    r = teacher.post(f"{url}/bookings", json={"starts_at": now_slot, "student": alice_name})
    assert r.status_code == 201 and r.json()["user"] == alice_name and r.json()["mine"] is False
    mine = next(x for x in alice.get("/hardware").json()["data"] if x["id"] == rig["id"])
    assert mine["current"]["mine"] and [b["id"] for b in mine["mine"]] == [r.json()["id"]]
    assert next(x for x in bob.get("/hardware").json()["data"] if x["id"] == rig["id"])["current"]["user"] is None
    # Bob cannot open a session on it: the slot on now is Alice's.
    r = bob.post("/sessions", json={"rig": "fractional", "hardware": rig["id"]})
    assert r.status_code == 409 and r.json()["error"]["code"] == "not_booked" and r.json()["error"]["field"] == \
        "hardware"
    assert bob.post(f"{url}/preempt").status_code == 403
    after = teacher.post(f"{url}/preempt").json()
    assert after["current"] is None
    slot = next(s for s in alice.get(f"{url}/slots").json()["data"]
                if datetime.fromisoformat(s["starts_at"]) == _now_slot())
    assert slot["status"] == "ended"
    # The pre-empted slot is closed to students; the instructor may give its rest to Bob.
    assert bob.post(f"{url}/bookings", json={"starts_at": now_slot}).status_code == 409
    r = teacher.post(f"{url}/bookings", json={"starts_at": now_slot, "student": bob_name})
    assert r.status_code == 201 and r.json()["user"] == bob_name
    r = teacher.post(f"{url}/bookings", json={"starts_at": now_slot, "student": "nobody-here"})
    assert r.status_code == 422 and r.json()["error"]["field"] == "student"
    teacher.delete(url)


def test_a_session_on_a_rig_of_another_course_is_not_found(sqlite_server, course):
    _, teacher, _ = course
    rig = _register(teacher, "Foreign")
    _, outsider = sqlite_server.user_client("student", "elsewhere", "out")
    r = outsider.post("/sessions", json={"rig": "fractional", "hardware": rig["id"]})
    assert r.status_code == 404 and r.json()["error"]["code"] == "not_found"
    outsider.close()
    teacher.delete(f"/hardware/{rig['id']}")


def test_a_board_that_does_not_answer_is_a_503_that_says_so_and_leaves_nothing_running(sqlite_server, course):
    _, teacher, students = course
    (alice_name, alice), _ = students
    with socket.socket() as s:  # a port with nobody listening
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    rig = _register(teacher, "Unplugged", f"socket://127.0.0.1:{port}")
    r = teacher.post(f"/hardware/{rig['id']}/bookings", json={"starts_at": _now_slot().isoformat(),
                                                              "student": alice_name})
    assert r.status_code == 201
    before = alice.get("/sessions").json()["count"]
    r = alice.post("/sessions", json={"rig": "fractional", "hardware": rig["id"], "run": True})
    assert r.status_code == 503, r.text
    err = r.json()["error"]
    assert err["code"] == "rig_unreachable" and err["field"] == "hardware" and "Unplugged" in err["message"]
    assert str(port) not in err["message"] and "socket://" not in err["message"]  # students never see addresses
    assert alice.get("/sessions").json()["count"] == before  # the refused create left nothing behind
    assert teacher.get(f"/hardware/{rig['id']}").json()["in_use"] is False
    teacher.delete(f"/hardware/{rig['id']}")


def test_the_emulators_pty_link_registers_and_a_plain_file_does_not(course, tmp_path):
    _, teacher, _ = course
    master, slave = os.openpty()
    try:
        link = Path(tempfile.mkdtemp(prefix="dynolab-rig-")) / "board"  # where hardware.emulator puts it
        link.symlink_to(os.ttyname(slave))
        rig = _register(teacher, "Pty", str(link))
        assert rig["address"] == str(link)
        teacher.delete(f"/hardware/{rig['id']}")
    finally:
        os.close(master)
        os.close(slave)
        link.unlink()
        link.parent.rmdir()
    plain = tmp_path / "notes.txt"
    plain.write_text("not a port")
    r = teacher.post("/hardware", json={"name": "File", "address": str(plain)})
    assert r.status_code == 422 and r.json()["error"]["field"] == "address"


def test_one_student_booking_many_slots_at_once_gets_no_more_than_the_limit(any_course):
    """Six slots asked for at the same moment by one student: the per-student limit (2) holds exactly."""
    _, teacher, students = any_course
    rig = _register(teacher, "Greedy")
    name, student = students[0]
    first = _now_slot() + timedelta(hours=30)
    for attempt in range(3):
        barrier = threading.Barrier(6)
        answers: list = [None] * 6

        def book(i: int, barrier: threading.Barrier = barrier, answers: list = answers, attempt: int = attempt) -> None:
            start = (first + timedelta(seconds=(10 * attempt + i) * SLOT_S)).isoformat()
            barrier.wait()
            answers[i] = student.post(f"/hardware/{rig['id']}/bookings", json={"starts_at": start})

        threads = [threading.Thread(target=book, args=(i,)) for i in range(6)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        won = [a for a in answers if a.status_code == 201]
        refused = [a.json()["error"] for a in answers if a.status_code != 201]
        assert len(won) == 2, [a.text for a in answers]
        assert all(e["code"] == "limit" and e["field"] == "starts_at" for e in refused), refused
        for a in won:
            assert student.delete(f"/hardware/{rig['id']}/bookings/{a.json()['id']}").status_code == 204
    teacher.delete(f"/hardware/{rig['id']}")
