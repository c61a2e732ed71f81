"""A session on a hardware rig stops when its booked slot ends (slots of 3 s here), the recording kept."""

from __future__ import annotations

import time
from datetime import UTC, datetime

SERVER_SETTINGS = {"rig_allowed_addresses": ["127.0.0.1:1024-65535"], "rig_slot_s": 3.0}


def test_the_rig_stops_when_the_booked_slot_ends(sqlite_server, rig_emulator, wait_for):
    username, student = sqlite_server.user_client("student", "slot-end", "se")
    _, teacher = sqlite_server.user_client("instructor", "slot-end", "te")
    rig = teacher.post("/hardware", json={"name": "Short", "address": rig_emulator.address}).json()
    now = datetime.now(UTC).timestamp()
    start = now - now % 3.0
    if start + 3.0 - now < 1.5:  # too little of this slot left to start in: the next one
        start += 3.0
    r = teacher.post(f"/hardware/{rig['id']}/bookings", json={
        "starts_at": datetime.fromtimestamp(start, UTC).isoformat(), "student": username})
    assert r.status_code == 201, r.text
    time.sleep(max(0.0, start - time.time()))
    s = student.post("/sessions", json={"rig": "fractional", "run": True, "hardware": rig["id"]})
    assert s.status_code == 201, s.text
    sid = s.json()["id"]

    def status() -> dict:
        student.get(f"/sessions/{sid}")  # a page polling it: not "gone"
        return next(x for x in student.get("/sessions").json()["data"] if x["id"] == sid)

    ended = wait_for(lambda: (x := status())["status"] == "stopped" and x, timeout=6)
    assert "booked slot" in ended["message"] and "ended" in ended["message"] and ended["samples"] > 0
    # Stopped soon after the slot ended (the manager looks each second; the poll adds its own delay).
    assert time.time() - (start + 3.0) < 2.5
    assert student.patch(f"/sessions/{sid}", json={"action": "run"}).status_code == 409
    student.delete(f"/sessions/{sid}")
    teacher.delete(f"/hardware/{rig['id']}")
    student.close()
    teacher.close()
