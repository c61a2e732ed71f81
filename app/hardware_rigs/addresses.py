"""Which board addresses an instructor may register: an allow-list, not a deny-list.

pyserial opens whatever it is given: ``/dev/tty`` (the server's own
terminal), ``/proc/self/fd/0``, ``socket://127.0.0.1:8000`` (the server
itself) or ``:22``. So only what a board can be is accepted: a USB serial
device (``/dev/serial/by-id/…``, ``/dev/ttyUSB*``, ``/dev/ttyACM*``), the
emulator's pty link (``<tmp>/dynolab-rig-*/board``, a link to a pty now), and
the sockets and device paths the operator lists in
``DYNOLAB_RIG_ALLOWED_ADDRESSES``.
"""

from __future__ import annotations

import os
import re
import stat
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from urllib.parse import urlsplit

from ..errors import InvalidInput

_USB_SERIAL = re.compile(r"^/dev/(ttyUSB\d{1,3}|ttyACM\d{1,3}|serial/by-id/[A-Za-z0-9._:+-]{1,200})$")
# The name hardware.emulator's pty link has: tempfile.mkdtemp(prefix="dynolab-rig-") / "board".
_EMULATOR_DIR = re.compile(r"^dynolab-rig-[A-Za-z0-9_]{1,64}$")
_PTY_SLAVE = re.compile(r"^/dev/pts/\d{1,6}$")
_HOST_PORT = re.compile(r"^(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.-]{1,253}):(\d{1,5})(?:-(\d{1,5}))?$")


@dataclass(frozen=True)
class SocketEntry:
    host: str
    low: int
    high: int


def parse_entry(entry: str) -> SocketEntry | str:
    """One entry of the operator's list: ``host:port``, ``host:low-high`` or a device path; ValueError if neither."""
    entry = entry.strip()
    if entry.startswith("/"):
        if ".." in entry.split("/"):
            raise ValueError(f"{entry!r}: a device path without '..'")
        return entry
    m = _HOST_PORT.match(entry)
    if not m:
        raise ValueError(f"{entry!r}: host:port, host:low-high or a device path (/dev/…)")
    low = int(m.group(2))
    high = int(m.group(3) or low)
    if not 0 < low <= high < 65536:
        raise ValueError(f"{entry!r}: ports 1..65535, low before high")
    return SocketEntry(m.group(1).strip("[]").lower(), low, high)


def _is_emulator_pty(path: str) -> bool:
    parent, name = os.path.split(path)
    if name != "board" or os.path.dirname(parent) != tempfile.gettempdir():
        return False
    if not _EMULATOR_DIR.match(os.path.basename(parent)):
        return False
    try:
        target = os.path.realpath(path, strict=True)
        return bool(_PTY_SLAVE.match(target)) and stat.S_ISCHR(os.stat(target).st_mode)
    except OSError:
        return False


def _socket_allowed(address: str, entries: Sequence[SocketEntry | str]) -> bool:
    try:
        url = urlsplit(address)
        port = url.port
    except ValueError:
        return False
    if url.scheme != "socket" or url.path or url.query or url.fragment or url.username or not url.hostname:
        return False
    host = url.hostname.lower()
    return any(isinstance(e, SocketEntry) and e.host == host and port is not None and e.low <= port <= e.high
               for e in entries)


def check_address(address: str, allowed: Sequence[str]) -> str:
    """The address if a board may be there, else :class:`InvalidInput` on ``address`` saying why."""
    address = address.strip()
    entries = [parse_entry(e) for e in allowed]
    if address.startswith("/"):
        if ".." in address.split("/"):
            why = "a path with '..' is refused"
        elif _USB_SERIAL.match(address) or address in entries or _is_emulator_pty(address):
            return address
        else:
            why = ("a serial port is a USB board's (/dev/serial/by-id/…, /dev/ttyUSB0, /dev/ttyACM0), the "
                   "emulator's --pty link (/tmp/dynolab-rig-…/board) or a path the operator lists in "
                   "DYNOLAB_RIG_ALLOWED_ADDRESSES")
    elif address.startswith("socket://"):
        if _socket_allowed(address, entries):
            return address
        listed = ", ".join(allowed) or "none listed"
        why = (f"a socket is accepted only at a host:port the operator lists in DYNOLAB_RIG_ALLOWED_ADDRESSES "
               f"({listed})")
    else:
        why = "a board is a serial port (/dev/…) or socket://HOST:PORT"
    raise InvalidInput(f"address: {address[:80]!r} is not a rig address this server accepts: {why}.",
                       field="address")
