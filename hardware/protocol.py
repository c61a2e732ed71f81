"""The rig-board protocol (docs/rig-protocol.md): message types, byte layouts, framing.

A frame on the wire is ``COBS(body ‖ CRC-16) 0x00``: ``body`` is one message
(a type byte, then its fields, little-endian, layouts below), the CRC is
CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, :func:`binascii.crc_hqx`) of
``body``, little-endian; COBS (the ``cobs`` package) removes every zero byte
so that 0x00 only ever ends a frame and a receiver resynchronises on it.
"""

from __future__ import annotations

import binascii
import struct
from dataclasses import astuple, dataclass, field
from typing import ClassVar

from cobs import cobs

#: Bumped on any change of a layout below; HELLO and CAPABILITIES carry it and must agree.
PROTOCOL_VERSION = 1
DELIMITER = b"\x00"
#: The longest body any message has, with room to spare; a longer chunk between delimiters is garbage.
MAX_BODY = 64

# Status bits of SENSOR and HEARTBEAT_ACK frames.
ST_RUNNING = 1 << 0  #: streaming at the control period
ST_WATCHDOG = 1 << 1  #: latched: no command within the watchdog time; motor 0 V, brake released
ST_ESTOP = 1 << 2  #: latched: e-stop received; motor 0 V, brake released
ST_LATE = 1 << 3  #: the command for the previous sample missed its tick: the outputs held their last value
ST_MOTOR_CLAMPED = 1 << 4  #: the board clamped a motor command to the declared motor-voltage limit
ST_BRAKE_CLAMPED = 1 << 5  #: the board clamped a brake command to the declared brake limit
ST_OVERSPEED = 1 << 6  #: latched: the tachometer read beyond the declared speed limit; outputs off
ST_BAD_FRAME = 1 << 7  #: the board dropped a corrupt frame since the last status it sent
ST_FREE_RUNNING = 1 << 8  #: emulator test mode: a period ends when its command arrives, not on a clock
ST_TRIPPED = ST_WATCHDOG | ST_ESTOP | ST_OVERSPEED

# CONFIGURED result codes.
CFG_OK = 0
CFG_BAD_PERIOD = 1
CFG_BAD_RANGE = 2
CFG_BAD_WATCHDOG = 3
CONFIG_RESULTS = {CFG_OK: "ok", CFG_BAD_PERIOD: "control period outside the board's range",
                  CFG_BAD_RANGE: "a converter range the board cannot set",
                  CFG_BAD_WATCHDOG: "watchdog time out of range"}

# ERROR codes (board → host).
ERR_UNKNOWN_TYPE = 1
ERR_BAD_LENGTH = 2
ERR_NOT_CONFIGURED = 3
ERR_VERSION = 4


class ProtocolError(ValueError):
    """A chunk between delimiters that is not a valid frame (the link layer counts these)."""


class CRCError(ProtocolError):
    pass


class Message:
    """One message type: ``TYPE`` its type byte, ``FORMAT`` its fields' struct layout after it."""

    TYPE: ClassVar[int]
    FORMAT: ClassVar[str]

    def pack(self) -> bytes:
        return bytes((self.TYPE,)) + struct.pack("<" + self.FORMAT, *astuple(self))  # type: ignore[call-overload]


# ---- host → board ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Hello(Message):
    TYPE: ClassVar[int] = 0x01
    FORMAT: ClassVar[str] = "H"
    version: int = PROTOCOL_VERSION


@dataclass(frozen=True)
class Configure(Message):
    """Control period, converter ranges and the safety limits the board enforces too (SI)."""

    TYPE: ClassVar[int] = 0x02
    FORMAT: ClassVar[str] = "IHffffffffff"
    period_us: int
    watchdog_ms: int
    motor_dac_range_v: float
    brake_dac_range_v: float
    tach_adc_range_v: float
    loadcell_adc_range_v: float
    motor_voltage_max_v: float
    motor_current_max_a: float
    speed_max_rad_s: float
    brake_power_max_w: float
    brake_temperature_max_c: float
    #: (rad/s)/V of the tachometer, so the board can check the speed limit on its own ADC reading.
    tach_gain_v_per_rad_s: float


@dataclass(frozen=True)
class Start(Message):
    """Sample index 0 now; a sensor frame every period from here on."""

    TYPE: ClassVar[int] = 0x03
    FORMAT: ClassVar[str] = ""


@dataclass(frozen=True)
class Command(Message):
    """The outputs for the period that starts at sample ``sample`` (DAC codes, two's complement)."""

    TYPE: ClassVar[int] = 0x04
    FORMAT: ClassVar[str] = "Ihh"
    sample: int
    motor_code: int
    brake_code: int

    def pack(self) -> bytes:  # the hot path: one a period
        return _COMMAND.pack(self.TYPE, self.sample, self.motor_code, self.brake_code)


@dataclass(frozen=True)
class Heartbeat(Message):
    TYPE: ClassVar[int] = 0x05
    FORMAT: ClassVar[str] = "I"
    seq: int


@dataclass(frozen=True)
class Stop(Message):
    """Stop streaming: motor 0 V, brake released, back to idle."""

    TYPE: ClassVar[int] = 0x06
    FORMAT: ClassVar[str] = ""


@dataclass(frozen=True)
class EStop(Message):
    """Latch the e-stop: motor 0 V, brake released, until CLEAR."""

    TYPE: ClassVar[int] = 0x07
    FORMAT: ClassVar[str] = ""


@dataclass(frozen=True)
class Clear(Message):
    """Clear a latched trip (watchdog, e-stop, overspeed); the board goes idle."""

    TYPE: ClassVar[int] = 0x08
    FORMAT: ClassVar[str] = ""


# ---- board → host ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Capabilities(Message):
    """The answer to HELLO: what the board is and can do."""

    TYPE: ClassVar[int] = 0x81
    FORMAT: ClassVar[str] = "HHHBBBBIIH16s"
    version: int
    firmware: int
    encoder_lines: int
    quadrature: int
    adc_bits: int
    dac_bits: int
    flags: int  #: bit 0: free-running emulator (periods end on commands, not on a clock)
    min_period_us: int
    max_period_us: int
    max_watchdog_ms: int
    board_id: bytes = field(default=b"")

    @property
    def name(self) -> str:
        return self.board_id.rstrip(b"\x00").decode("ascii", "replace")


CAP_FREE_RUNNING = 1


@dataclass(frozen=True)
class Configured(Message):
    TYPE: ClassVar[int] = 0x82
    FORMAT: ClassVar[str] = "BIH"
    result: int
    period_us: int
    watchdog_ms: int


@dataclass(frozen=True)
class Sensor(Message):
    """What the instruments read at the start of sample ``sample``, and what the outputs held."""

    TYPE: ClassVar[int] = 0x83
    FORMAT: ClassVar[str] = "IIihhhhH"
    sample: int
    board_time_us: int  #: the board's free-running µs clock (wraps after 2³² µs ≈ 71.6 min)
    encoder_count: int  #: ×4 quadrature counts since START (signed)
    tach_code: int  #: ADC code of the tachometer channel
    loadcell_code: int  #: ADC code of the load-cell conditioner channel
    motor_code: int  #: DAC code the motor output held over the period that just ended
    brake_code: int  #: DAC code the brake output held over the period that just ended
    status: int

    def pack(self) -> bytes:  # the hot path: one a period
        return _SENSOR_OUT.pack(self.TYPE, self.sample, self.board_time_us, self.encoder_count, self.tach_code,
                                self.loadcell_code, self.motor_code, self.brake_code, self.status)


@dataclass(frozen=True)
class HeartbeatAck(Message):
    TYPE: ClassVar[int] = 0x85
    FORMAT: ClassVar[str] = "IIH"
    seq: int
    board_time_us: int
    status: int


@dataclass(frozen=True)
class Error(Message):
    TYPE: ClassVar[int] = 0x8F
    FORMAT: ClassVar[str] = "BB"
    code: int
    message_type: int


MESSAGES: dict[int, type[Message]] = {m.TYPE: m for m in (Hello, Configure, Start, Command, Heartbeat, Stop, EStop,
                                                          Clear, Capabilities, Configured, Sensor, HeartbeatAck,
                                                          Error)}
_SIZES = {t: struct.calcsize("<" + m.FORMAT) for t, m in MESSAGES.items()}
_SENSOR = struct.Struct("<" + Sensor.FORMAT)
_SENSOR_OUT = struct.Struct("<B" + Sensor.FORMAT)
_COMMAND = struct.Struct("<B" + Command.FORMAT)


def encode(message: Message) -> bytes:
    """One frame, delimiter included."""
    return frame(message.pack())


def frame(body: bytes, crc_xor: int = 0) -> bytes:
    """``body`` framed; ``crc_xor`` spoils the CRC (the emulator's fault injection)."""
    crc = binascii.crc_hqx(body, 0xFFFF) ^ crc_xor
    return cobs.encode(body + crc.to_bytes(2, "little")) + DELIMITER


def decode(chunk: bytes) -> Message:
    """The message of one frame (without its delimiter); :class:`ProtocolError` if it is not one."""
    if not chunk or len(chunk) > MAX_BODY + 8:
        raise ProtocolError(f"a frame of {len(chunk)} bytes")
    try:
        raw = cobs.decode(chunk)
    except cobs.DecodeError as exc:
        raise ProtocolError(f"not COBS: {exc}") from None
    if len(raw) < 3:
        raise ProtocolError(f"a frame of {len(raw)} bytes")
    body, crc = raw[:-2], int.from_bytes(raw[-2:], "little")
    if binascii.crc_hqx(body, 0xFFFF) != crc:
        raise CRCError("CRC mismatch")
    kind = MESSAGES.get(body[0])
    if kind is None:
        raise ProtocolError(f"unknown message type 0x{body[0]:02x}")
    if len(body) - 1 != _SIZES[body[0]]:
        raise ProtocolError(f"{kind.__name__} of {len(body) - 1} bytes, expected {_SIZES[body[0]]}")
    if kind is Sensor:  # the hot path: skip the generic unpacking
        return Sensor(*_SENSOR.unpack_from(body, 1))
    return kind(*struct.unpack_from("<" + kind.FORMAT, body, 1))


class FrameReader:
    """Bytes in, messages out: splits on the delimiter, counts what it drops.

    ``crc_errors`` frames whose CRC failed, ``bad_frames`` other undecodable
    chunks (garbage, truncation), ``garbage_bytes`` the bytes they held.
    """

    def __init__(self) -> None:
        self._buffer = bytearray()
        self.crc_errors = 0
        self.bad_frames = 0
        self.garbage_bytes = 0

    def feed(self, data: bytes) -> list[Message]:
        self._buffer += data
        if DELIMITER not in data:
            if len(self._buffer) > 4 * MAX_BODY:  # no delimiter for this long: line noise
                self.garbage_bytes += len(self._buffer)
                self.bad_frames += 1
                self._buffer.clear()
            return []
        *chunks, rest = self._buffer.split(DELIMITER)
        self._buffer = bytearray(rest)
        out = []
        for chunk in chunks:
            if not chunk:
                continue
            try:
                out.append(decode(bytes(chunk)))
            except CRCError:
                self.crc_errors += 1
                self.garbage_bytes += len(chunk)
            except ProtocolError:
                self.bad_frames += 1
                self.garbage_bytes += len(chunk)
        return out
