"""The server's shutdown stops a hardware rig: the board drives nothing once the server is gone, and the
session comes back stopped with its recording and the run's jitter."""

from __future__ import annotations

import time
from datetime import UTC, datetime

# The emulator listens on loopback at the kernel's choice of port.
EMULATOR_PORTS = ["127.0.0.1:1024-65535"]


def test_a_server_shut_down_mid_run_leaves_the_rig_stopped(start_live, make_settings, tmp_path, rig_emulator,
                                                            wait_for):
    settings = make_settings(tmp_path, rig_allowed_addresses=EMULATOR_PORTS)
    live = start_live(settings)
    username, student = live.user_client("student", "down", "sd")
    _, teacher = live.user_client("instructor", "down", "td")
    rig = teacher.post("/hardware", json={"name": "Down", "address": rig_emulator.address}).json()
    now = datetime.now(UTC).timestamp()
    slot = datetime.fromtimestamp(now - now % rig["slot_s"], UTC).isoformat()
    assert teacher.post(f"/hardware/{rig['id']}/bookings", json={"starts_at": slot, "student": username}).is_success
    sid = student.post("/sessions", json={"rig": "fractional", "run": True, "recording": True,
                                          "hardware": rig["id"]}).json()["id"]
    wait_for(lambda: student.get(f"/sessions/{sid}").json()["samples"] > 300, timeout=30)
    assert rig_emulator.outputs()["motor_v"] != 0  # the step's command is on the motor
    student.close()
    teacher.close()
    live.shut_down()
    deadline = time.monotonic() + 3
    while (out := rig_emulator.outputs())["motor_v"] != 0 or out["brake_coil_v"] != 0:
        assert time.monotonic() < deadline, out
        time.sleep(0.05)

    again = start_live(settings)
    with again.client() as c:
        c.headers.update(again.bearer(username))
        s = c.get(f"/sessions/{sid}").json()
        assert s["status"] == "stopped" and "shut down" in s["message"] and s["hardware"]["name"] == "Down"
        csv = c.get(f"/sessions/{sid}/recording.csv").text
    assert any("loop jitter p50" in ln for ln in csv.splitlines() if ln.startswith("#"))
    assert len([ln for ln in csv.splitlines() if not ln.startswith("#")]) == s["samples"] + 1
