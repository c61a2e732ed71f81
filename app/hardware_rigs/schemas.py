"""What the hardware-rig API accepts and returns."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Literal

from pydantic import BaseModel, Field, field_validator

from ..schemas import SessionName, StrictModel


class _Utc(BaseModel):
    @field_validator("starts_at", "ends_at", "ended_at", check_fields=False)
    @classmethod
    def _utc(cls, value: datetime | None) -> datetime | None:
        return value if value is None or value.tzinfo is not None else value.replace(tzinfo=UTC)


# What the document publishes: a USB serial device, or a TCP port on loopback. The service's allow-list
# (app/hardware_rigs/addresses.py) decides: a socket only where the operator lists it, and the emulator's pty
# link, which only the machine can tell. Regexes that Python's re and ECMA regex read alike.
_PORT = r"(?:[1-9][0-9]{0,3}|[1-5][0-9]{4}|6[0-4][0-9]{3}|65[0-4][0-9]{2}|655[0-2][0-9]|6553[0-5])"
# The USB serial devices the allow-list takes without the operator's list (app/hardware_rigs/addresses.py).
_SERIAL = r"/dev/(?:ttyUSB[0-9]{1,3}|ttyACM[0-9]{1,3}|serial/by-id/[A-Za-z0-9._:+-]{1,200})"
_SOCKET = rf"socket://(?:127\.0\.0\.1|localhost|\[::1\]):{_PORT}"
ADDRESS_PATTERN = rf"^(?:{_SERIAL}|{_SOCKET})$"


class HardwareRigCreate(StrictModel):
    name: SessionName = Field(min_length=1, max_length=64, description="What students see in the rig chooser.")
    kind: Literal["fractional"] = Field("fractional", description="The rig the board carries.")
    # The pattern is only published: the service's message says more than pydantic's, and also takes the
    # emulator's --pty path (a terminal device now), which the document cannot know.
    address: str = Field(min_length=1, max_length=300, json_schema_extra={"pattern": ADDRESS_PATTERN},
                         description="The board's serial port (/dev/ttyUSB0, /dev/serial/by-id/…) or the "
                         "emulator's socket://127.0.0.1:PORT; also the emulator's --pty path (a terminal device).")


class LinkPublic(BaseModel):
    """The board link of the session driving the rig now, as the hardware layer measures it."""

    state: str = Field(description="connected, faulted, closed, …")
    fault: str | None = Field(None, description="The last fault the board or the link reported, in words.")
    jitter_p50_s: float | None = Field(None, description="Median deviation of a control period from its "
                                       "nominal length (s).")
    jitter_p99_s: float | None = Field(None, description="99th percentile of that deviation (s).")
    missed_deadlines: int = Field(0, description="Control periods that went by without their command.")
    lost_frames: int = Field(0, description="Sensor frames the board sent that never arrived.")
    clamps: int = Field(0, description="Commands outside the safety limits, clamped (and never sent as asked).")


class BookingPublic(_Utc):
    id: int
    rig_id: int
    rig_name: str
    starts_at: datetime
    ends_at: datetime
    ended_at: datetime | None = Field(None, description="Set when an instructor pre-empted it.")
    user: str | None = Field(None, description="Whose it is: shown to its owner and the course's instructors.")
    mine: bool


class HardwareRigPublic(BaseModel):
    id: int
    name: str
    kind: str
    address: str | None = Field(description="The board's address; shown to instructors only.")
    in_use: bool = Field(description="A session is driving the rig now.")
    session: str | None = Field(None, description="That session's id (instructors only).")
    link: LinkPublic | None = Field(None, description="The board link of the session driving it, or as the "
                                    "last one left it (instructors only).")
    current: BookingPublic | None = Field(None, description="The booking whose slot is on now (its owner "
                                          "is named to instructors and to the owner).")
    mine: list[BookingPublic] = Field(description="Your bookings of this rig, on now or to come.")
    slot_s: float = Field(description="Length of one slot (s).")


class HardwareRigsPublic(BaseModel):
    data: list[HardwareRigPublic]
    count: int


class SlotPublic(_Utc):
    starts_at: datetime
    ends_at: datetime
    status: Literal["free", "booked", "yours", "ended"]
    booking: int | None = Field(None, description="The booking's id (yours, or any to an instructor).")
    user: str | None = Field(None, description="Who booked it (instructors only).")


class SlotsPublic(BaseModel):
    rig_id: int
    slot_s: float
    data: list[SlotPublic]
    count: int


class BookingCreate(StrictModel):
    starts_at: datetime = Field(description="The slot's start (a whole multiple of slot_s since the epoch, UTC).")
    student: str | None = Field(None, max_length=64, description="Instructors: book it for this student.")
