"""Framing and layouts of the rig-board protocol (docs/rig-protocol.md), byte for byte."""

from __future__ import annotations

import binascii
import struct

import pytest

from hardware import protocol as P

EXAMPLES = [
    P.Hello(), P.Configure(1000, 50, 10.0, 10.0, 10.0, 5.0, 10.0, 6.0, 18.0, 75.0, 100.0, 0.5), P.Start(),
    P.Command(123456, -2048, 2047), P.Heartbeat(7), P.Stop(), P.EStop(), P.Clear(),
    P.Capabilities(1, 3, 1024, 4, 12, 12, 1, 100, 100_000, 5000, b"dynolab-emu".ljust(16, b"\0")),
    P.Configured(0, 1000, 50), P.Sensor(2**32 - 1, 99, -(2**31), -2048, 2047, 0, 0, 0xFFFF),
    P.HeartbeatAck(7, 12, P.ST_RUNNING), P.Error(P.ERR_UNKNOWN_TYPE, 0x42),
]


@pytest.mark.parametrize("message", EXAMPLES, ids=lambda m: type(m).__name__)
def test_every_message_round_trips_and_its_frame_holds_no_zero_but_the_delimiter(message):
    frame = P.encode(message)
    assert frame.endswith(b"\x00") and b"\x00" not in frame[:-1]
    assert P.decode(frame[:-1]) == message


def test_the_crc_is_crc16_ccitt_false_little_endian_after_the_body():
    assert binascii.crc_hqx(b"123456789", 0xFFFF) == 0x29B1  # the catalogue's check value
    from cobs import cobs

    raw = cobs.decode(P.encode(P.Command(1, 2, 3))[:-1])
    body = bytes([0x04]) + struct.pack("<Ihh", 1, 2, 3)
    assert raw == body + binascii.crc_hqx(body, 0xFFFF).to_bytes(2, "little")
    # The sensor frame, the one sent each period: 23 bytes of body, 27 on the wire.
    assert len(P.Sensor(0, 0, 0, 0, 0, 0, 0, 0).pack()) == 23
    assert len(P.encode(P.Sensor(1, 1, 1, 1, 1, 1, 1, 1))) == 27


def test_the_reader_resynchronises_on_the_delimiter_and_counts_what_it_drops():
    reader = P.FrameReader()
    good = P.encode(P.Heartbeat(1))
    spoiled = P.frame(P.Heartbeat(2).pack(), crc_xor=0x1234)
    stream = b"\x13\x37garbage\x00" + good + spoiled + good[:5]
    assert reader.feed(stream) == [P.Heartbeat(1)]
    assert (reader.crc_errors, reader.bad_frames) == (1, 1)
    assert reader.feed(good[5:]) == [P.Heartbeat(1)]  # a frame split across reads


def test_a_wrong_length_or_unknown_type_is_a_protocol_error_not_a_message():
    with pytest.raises(P.ProtocolError, match="Command of 3 bytes"):
        P.decode(P.frame(bytes([0x04, 1, 2, 3]))[:-1])
    with pytest.raises(P.ProtocolError, match="unknown message type 0x42"):
        P.decode(P.frame(bytes([0x42]))[:-1])
