"""The per-student storage quota (issue 9, item 8): shown with what is used,
enforced by stopping the recording and refusing runs, freed by deleting."""

from __future__ import annotations

import time

from app.live.session import recorded_columns
from sim.rigs import RIGS

FRACTIONAL = RIGS["fractional"]
# Bytes a recorded sample of the default (PID) rig takes: its 13 signals, not the other laws' internals.
ROW = 8 * len(recorded_columns(FRACTIONAL, FRACTIONAL.settings.defaults()))

QUOTA = 300_000  # ~2.9 s of the fractional rig at 1 kHz (104 B a sample)
SERVER_SETTINGS = {"storage_quota_per_student_bytes": QUOTA, "disk_free_floor_bytes": 0}


def wait_for(predicate, timeout_s: float = 15.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError("condition not met in time")


def test_a_student_over_the_quota_is_stopped_refused_and_freed_by_a_delete(sqlite_server):
    _, c = sqlite_server.user_client()
    assert c.get("/storage").json() == {"used_bytes": 0, "quota_bytes": QUOTA, "disk_ok": True,
                                        "recording_bytes_per_s": 0.0, "minutes_left": None}
    sid = c.post("/sessions", json={"rig": "fractional", "run": True, "recording": True}).json()["id"]
    stopped = wait_for(lambda: (s := c.get(f"/sessions/{sid}").json())["status"] == "stopped" and s)
    assert "storage quota of 0.3 MB" in stopped["message"] and "kept" in stopped["message"]
    used = c.get("/storage").json()["used_bytes"]
    assert used == stopped["recorded_samples"] * ROW == stopped["recorded_bytes"]
    # Checked each second: at most about a second of recording past the quota.
    assert QUOTA <= used <= QUOTA + ROW * 1500
    r = c.patch(f"/sessions/{sid}", json={"action": "run"})
    assert r.status_code == 507 and r.json()["error"]["code"] == "quota", r.text
    # Record switched off and on again: no room for it, said on the field that asked.
    assert c.patch(f"/sessions/{sid}", json={"recording": False}).json()["recording"] is False
    r = c.patch(f"/sessions/{sid}", json={"recording": True})
    assert r.status_code == 507 and r.json()["error"] | {"message": ""} == {"code": "quota", "field": "recording",
                                                                           "message": ""}, r.text
    assert c.get(f"/sessions/{sid}").json()["recording"] is False
    other = c.post("/sessions", json={"rig": "fractional", "run": True})
    assert other.status_code == 507
    assert c.delete(f"/sessions/{sid}").status_code == 204
    assert c.get("/storage").json()["used_bytes"] == 0
    again = c.post("/sessions", json={"rig": "fractional", "run": True})
    assert again.status_code == 201 and again.json()["status"] == "running"
    c.delete(f"/sessions/{again.json()['id']}")
    c.close()


def test_instructors_have_no_quota(sqlite_server):
    _, c = sqlite_server.user_client(role="instructor")
    assert c.get("/storage").json()["quota_bytes"] is None
    c.close()
