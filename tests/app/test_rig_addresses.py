"""An instructor registers a board only where a board can be (issue 20, 7).

Before, any loopback port (the server's own, :22), /dev/tty and /proc/self/fd/0 were 201: pyserial opens
whatever it is given. Now USB serial devices and the emulator's pty are accepted, and sockets only at the
host:port pairs the operator lists in DYNOLAB_RIG_ALLOWED_ADDRESSES.
"""

from __future__ import annotations

import os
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
