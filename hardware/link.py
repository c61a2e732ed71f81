"""The server's end of the serial link to a rig board (pyserial): handshake, configure, frames, timeouts.

Every way the link can fail is a :class:`LinkError` whose message says what
happened and what to check; the real-time loop (:mod:`hardware.realtime`)
turns it into the rig's fault.
"""

from __future__ import annotations

import select
import time
from collections.abc import Callable
from typing import TypeVar

import serial

from . import protocol as P

#: 921 600 baud carries a 27-byte sensor frame and a 12-byte command each ms with room to spare
#: (a USB CDC board ignores it; the emulator's pty and TCP ignore it too).
BAUD = 921_600
M = TypeVar("M", bound=P.Message)


class LinkError(ConnectionError):
    """The link to the board failed; the message is for the student and the instructor."""


class VersionMismatch(LinkError):
    pass


class BoardSilent(LinkError):
    pass


class CablePulled(LinkError):
    pass


class LinkCorrupt(LinkError):
    pass


class BoardRefused(LinkError):
    pass


class BoardTripped(LinkError):
    pass


class Link:
    """One open serial link: ``address`` a device path or a pyserial URL (``socket://127.0.0.1:PORT``)."""

    def __init__(self, address: str, clock: Callable[[], float] = time.monotonic):
        self.address = address
        self.clock = clock
        try:
            self.port = serial.serial_for_url(address, baudrate=BAUD, timeout=0, write_timeout=1.0, exclusive=True)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise CablePulled(f"cannot open the rig board at {address}: {exc} (is it plugged in and not in use?)") \
                from None
        self.reader = P.FrameReader()
        self._fileno = self.port.fileno()

    def send(self, message: P.Message) -> None:
        self.write(P.encode(message))

    def write(self, data: bytes) -> None:
        try:
            self.port.write(data)
        except (serial.SerialException, OSError) as exc:
            raise CablePulled(f"the link to the rig board closed while sending ({exc}): cable pulled or board "
                              "powered off") from None

    def receive(self, timeout_s: float) -> list[P.Message]:
        """The messages that arrive within ``timeout_s`` (returns as soon as any bytes come)."""
        try:
            ready, _, _ = select.select([self._fileno], [], [], max(timeout_s, 0.0))
            if not ready:
                return []
            data = self.port.read(65536)
        except (serial.SerialException, OSError) as exc:
            raise CablePulled(f"the link to the rig board closed ({exc}): cable pulled or board powered off") \
                from None
        if not data:
            raise CablePulled("the link to the rig board closed (no data where data was signalled): cable pulled "
                              "or board powered off")
        return self.reader.feed(data)

    def request(self, message: P.Message, answer: type[M], timeout_s: float) -> M:
        """Send ``message`` and wait for the first ``answer``; other messages are dropped."""
        self.send(message)
        deadline = self.clock() + timeout_s
        while (left := deadline - self.clock()) > 0:
            for msg in self.receive(left):
                if isinstance(msg, answer):
                    return msg
                if isinstance(msg, P.Error) and msg.message_type == message.TYPE:
                    raise BoardRefused(f"the rig board refused {type(message).__name__} (error code {msg.code})")
        corrupt = self.reader.crc_errors + self.reader.bad_frames
        detail = f"; {corrupt} corrupt frames came instead" if corrupt else ""
        raise BoardSilent(f"the rig board did not answer {type(message).__name__} within {timeout_s * 1e3:.0f} ms"
                          f"{detail}: is it powered and is this its port?")

    def handshake(self, timeout_s: float = 1.0) -> P.Capabilities:
        """HELLO ↔ CAPABILITIES; the versions must agree. A leading delimiter ends any half frame at the board."""
        try:
            self.port.reset_input_buffer()
        except (serial.SerialException, OSError, AttributeError):
            pass
        self.write(P.DELIMITER)
        caps = self.request(P.Hello(P.PROTOCOL_VERSION), P.Capabilities, timeout_s)
        if caps.version != P.PROTOCOL_VERSION:
            raise VersionMismatch(f"the rig board '{caps.name}' speaks protocol version {caps.version}, this server "
                                  f"speaks version {P.PROTOCOL_VERSION}: update the board's firmware or the server")
        return caps

    def configure(self, message: P.Configure, timeout_s: float = 1.0) -> P.Configured:
        answer = self.request(message, P.Configured, timeout_s)
        if answer.result != P.CFG_OK:
            reason = P.CONFIG_RESULTS.get(answer.result, f"code {answer.result}")
            raise BoardRefused(f"the rig board refused the configuration: {reason} (period {message.period_us} µs, "
                               f"watchdog {message.watchdog_ms} ms)")
        return answer

    def heartbeat(self, seq: int, timeout_s: float = 0.5) -> tuple[P.HeartbeatAck, float]:
        """One round trip: the board's answer and the time it took (s)."""
        t0 = self.clock()
        ack = self.request(P.Heartbeat(seq), P.HeartbeatAck, timeout_s)
        return ack, self.clock() - t0

    def close(self) -> None:
        try:
            self.port.close()
        except (serial.SerialException, OSError):
            pass
