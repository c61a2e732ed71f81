"""An instructor registers a board only where a board can be (issue 20, 7).

Before, any loopback port (the server's own, :22), /dev/tty and /proc/self/fd/0 were 201: pyserial opens
whatever it is given. Now USB serial devices and the emulator's pty are accepted, and sockets only at the
host:port pairs the operator lists in DYNOLAB_RIG_ALLOWED_ADDRESSES.
"""

from __future__ import annotations

import os
from datetime import UTC, datetime
from urllib.parse import urlsplit

import pytest

from hardware.emulator import EmulatorProcess

LISTED = "127.0.0.1:5555"
SERVER_SETTINGS = {"rig_allowed_addresses": [LISTED, "[::1]:6000-6002"]}


@pytest.fixture(scope="module")
def teacher(sqlite_server):
    _, c = sqlite_server.user_client("instructor", "addr", "teach")
    yield c
    for rig in c.get("/hardware").json()["data"]:
        c.delete(f"/hardware/{rig['id']}")
    c.close()


def _register(teacher, address):
    return teacher.post("/hardware", json={"name": f"rig-{os.urandom(4).hex()}", "address": address})


def test_the_servers_own_port_and_other_local_files_are_refused_naming_the_field(sqlite_server, teacher, tmp_path):
    own = urlsplit(sqlite_server.base_url).port
    master, slave = os.openpty()
    try:
        stray_pty = tmp_path / "board"  # a pty, but not where the emulator puts its link
        stray_pty.symlink_to(os.ttyname(slave))
        refused = [f"socket://127.0.0.1:{own}", "socket://127.0.0.1:22", "socket://127.0.0.1:5556",
                   "socket://localhost:5555", "socket://127.0.0.1:5555?logging=debug", "socket://[::1]:6003",
                   "/dev/tty", "/proc/self/fd/0", "/dev/pts/0", os.ttyname(slave), "/dev/null", "/dev/sda",
                   "/dev/ttyUSB0/../../etc/passwd", str(stray_pty), "rfc2217://127.0.0.1:5555"]
        for address in refused:
            r = _register(teacher, address)
            assert r.status_code == 422, (address, r.text)
            error = r.json()["error"]
            assert error["field"] == "address" and "not a rig address this server accepts" in error["message"]
    finally:
        os.close(master)
        os.close(slave)
    r = _register(teacher, f"socket://127.0.0.1:{own}")
    assert "DYNOLAB_RIG_ALLOWED_ADDRESSES" in r.json()["error"]["message"], "says how to allow one"
    assert not teacher.get("/hardware").json()["data"]


def test_usb_boards_the_emulators_pty_and_listed_sockets_register(teacher):
    with EmulatorProcess("pty", seed=3) as emulator:
        accepted = ["/dev/ttyUSB0", "/dev/ttyACM3", "/dev/serial/by-id/usb-Arduino_Uno_7573530-if00",
                    f"socket://{LISTED}", "socket://[::1]:6001", emulator.address]
        for address in accepted:
            r = _register(teacher, address)
            assert r.status_code == 201, (address, r.text)
            assert r.json()["address"] == address


def test_a_rig_whose_address_left_the_list_is_not_opened(start_live, make_settings, tmp_path):
    """Registered while the operator listed its port; after a restart without it, a session refuses the rig."""
    live = start_live(make_settings(tmp_path, rig_allowed_addresses=["127.0.0.1:5557"]))
    student_name, student = live.user_client("student", "gone", "sg")
    _, teacher = live.user_client("instructor", "gone", "tg")
    rig = teacher.post("/hardware", json={"name": "Gone", "address": "socket://127.0.0.1:5557"}).json()
    now = datetime.now(UTC).timestamp()
    slot = datetime.fromtimestamp(now - now % rig["slot_s"], UTC).isoformat()
    assert teacher.post(f"/hardware/{rig['id']}/bookings", json={"starts_at": slot, "student": student_name}).is_success
    headers = dict(student.headers)
    student.close()
    teacher.close()
    live.shut_down()
    again = start_live(make_settings(tmp_path))
    with again.client() as c:
        c.headers.update(headers)
        r = c.post("/sessions", json={"rig": "fractional", "hardware": rig["id"]})
    assert r.status_code == 409, r.text
    error = r.json()["error"]
    assert (error["code"], error["field"]) == ("rig_address", "hardware") and "Gone" in error["message"]
    assert "5557" not in error["message"], "a student never sees the address"
