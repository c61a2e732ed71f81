"""Registered hardware rigs and their bookings, in the database.

Slots are a fixed grid: slot ``k`` of a rig runs from ``k·slot_s`` to
``(k+1)·slot_s`` seconds after the Unix epoch (UTC). A booking names one
slot, and the unique (rig, start) constraint means two bookings of one slot
cannot both commit, whichever way the requests race: that constraint is the
"one owner at a time" of a physical rig. Who may do what is decided here,
once: the course's instructors register, delete, pre-empt and book for any
student of the course; a student sees the course's rigs (not their
addresses), books and cancels their own slots.
"""

from __future__ import annotations

import math
import os
import re
import stat
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from typing import Any

from sqlalchemy import delete, func, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from sim.rigs import RIGS

from ..errors import Conflict, Forbidden, InvalidInput, LimitReached, NotFound
from ..live.hardware import HardwareBinding
from ..models import Booking, HardwareRig, User, utcnow
from .schemas import ADDRESS_PATTERN

#: The rigs a board can drive (the protocol carries the fractional rig's instruments).
HARDWARE_KINDS = ("fractional",)

_ADDRESS = re.compile(ADDRESS_PATTERN)


def _is_terminal(path: str) -> bool:
    try:
        return stat.S_ISCHR(os.stat(path).st_mode)
    except OSError:
        return False


def check_address(address: str) -> str:
    """A board's address as pyserial opens it: ``/dev/…`` (plugged in or not), another path that is a
    terminal device now (the emulator's ``--pty`` link), or ``socket://127.0.0.1:PORT``."""
    address = address.strip()
    if _ADDRESS.match(address) or (address.startswith("/") and len(address) <= 300 and _is_terminal(address)):
        return address
    raise InvalidInput("address: a serial port (/dev/ttyUSB0, /dev/serial/by-id/…), a terminal device's path "
                       "(the emulator's --pty) or the emulator on this machine (socket://127.0.0.1:PORT); other "
                       "network hosts and files are refused", field="address")


def as_utc(value: datetime) -> datetime:
    """SQLite gives datetimes back without their zone; they were stored in UTC."""
    return value if value.tzinfo is not None else value.replace(tzinfo=UTC)


def slot_start(at: datetime, slot_s: float) -> datetime:
    """The start of the slot holding ``at``."""
    t = math.floor(as_utc(at).timestamp() / slot_s + 1e-9) * slot_s
    return datetime.fromtimestamp(t, UTC)


# Who asks.

def _instructor_of(user: User, rig: HardwareRig) -> None:
    if not user.is_instructor or user.course_id != rig.course_id:
        raise Forbidden("Only an instructor of this rig's course may do this.")


def rigs_of(db: Session, user: User) -> list[HardwareRig]:
    if user.course_id is None:
        return []
    return list(db.scalars(select(HardwareRig).where(HardwareRig.course_id == user.course_id)
                           .order_by(HardwareRig.name)))


def get_rig(db: Session, rig_id: int, user: User) -> HardwareRig:
    """The rig if it is of ``user``'s course; 404 otherwise (ids of other courses cannot be probed)."""
    rig = db.get(HardwareRig, rig_id)
    if rig is None or user.course_id is None or rig.course_id != user.course_id:
        raise NotFound(f"No hardware rig {rig_id}.")
    return rig


def register(db: Session, user: User, name: str, kind: str, address: str) -> HardwareRig:
    if not user.is_instructor or user.course_id is None:
        raise Forbidden("Only an instructor with a course may register a rig.")
    if kind not in HARDWARE_KINDS or kind not in RIGS:
        raise InvalidInput(f"kind: a board drives the {', '.join(HARDWARE_KINDS)} rig", field="kind")
    rig = HardwareRig(name=name.strip(), kind=kind, address=check_address(address), course_id=user.course_id,
                      created_by=user.id)
    try:
        with db.begin_nested():
            db.add(rig)
    except IntegrityError:
        raise Conflict(f"Your course already has a rig named {name!r}.", field="name") from None
    return rig


def remove(db: Session, user: User, rig: HardwareRig) -> None:
    _instructor_of(user, rig)
    db.delete(rig)


# Bookings.

@dataclass(frozen=True)
class Slot:
    starts_at: datetime
    ends_at: datetime
    booking: Booking | None


def slots(db: Session, rig: HardwareRig, now: datetime, span_s: float, slot_s: float) -> list[Slot]:
    """The slots from the current one to ``span_s`` ahead, each with its booking if any."""
    first = slot_start(now, slot_s)
    n = max(1, math.ceil(span_s / slot_s))
    last = first + timedelta(seconds=n * slot_s)
    taken = {as_utc(b.starts_at).timestamp(): b for b in db.scalars(
        select(Booking).where(Booking.rig_id == rig.id, Booking.starts_at >= first, Booking.starts_at < last))}
    out = []
    for k in range(n):
        start = first + timedelta(seconds=k * slot_s)
        out.append(Slot(start, start + timedelta(seconds=slot_s), taken.get(start.timestamp())))
    return out


def book(db: Session, user: User, rig: HardwareRig, starts_at: datetime, student: str | None,
         slot_s: float, horizon_s: float, per_student: int) -> Booking:
    """Book the slot starting at ``starts_at`` for the caller (or, an instructor's, for ``student``)."""
    now = utcnow()
    start = as_utc(starts_at)
    # The range first: a date far from now is refused before any arithmetic could overflow on it.
    if start > now + timedelta(seconds=horizon_s):
        raise InvalidInput(f"starts_at: slots may be booked at most {horizon_s / 86400:g} days ahead",
                           field="starts_at")
    if start <= now - timedelta(seconds=slot_s):
        raise InvalidInput("starts_at: that slot is over", field="starts_at")
    if abs(slot_start(start, slot_s).timestamp() - start.timestamp()) > 1e-3:
        raise InvalidInput(f"starts_at: slots start every {slot_s:g} s (UTC); {start.isoformat()} is not a "
                           f"slot's start", field="starts_at")
    end = start + timedelta(seconds=slot_s)
    if end <= now:
        raise InvalidInput("starts_at: that slot is over", field="starts_at")
    owner = user
    if student is not None:
        _instructor_of(user, rig)
        found = db.scalar(select(User).where(User.username == student))
        if found is None or found.course_id != rig.course_id:
            raise InvalidInput(f"student: no student {student!r} in this rig's course", field="student")
        owner = found
    elif not user.is_instructor:
        # Several server processes on PostgreSQL: the student's row locked until the commit serialises their
        # bookings across processes too (SQLite has one writer and the route's lock; FOR UPDATE is dropped).
        db.scalar(select(User.id).where(User.id == user.id).with_for_update())
        held = db.scalar(select(func.count()).select_from(Booking).where(
            Booking.rig_id == rig.id, Booking.user_id == user.id, Booking.ends_at > now,
            Booking.ended_at.is_(None)))
        if (held or 0) >= per_student:
            raise LimitReached(f"You hold {held} slots of {rig.name} already, the most a student may; cancel "
                               f"one first.", field="starts_at")
    if user.is_instructor:
        # An instructor may give a pre-empted slot's rest to someone else: the ended booking makes way.
        db.execute(delete(Booking).where(Booking.rig_id == rig.id, Booking.starts_at == start,
                                         Booking.ended_at.is_not(None)))
    booking = Booking(rig_id=rig.id, user_id=owner.id, starts_at=start, ends_at=end, booked_by=user.id)
    try:
        with db.begin_nested():
            db.add(booking)
    except IntegrityError:
        raise Conflict(f"The slot {start:%H:%M}–{end:%H:%M} UTC of {rig.name} is already booked.",
                       field="starts_at") from None
    return booking


def booking_of(db: Session, rig: HardwareRig, booking_id: int) -> Booking:
    booking = db.get(Booking, booking_id)
    if booking is None or booking.rig_id != rig.id:
        raise NotFound(f"No booking {booking_id} of {rig.name}.")
    return booking


def cancel(db: Session, user: User, rig: HardwareRig, booking: Booking) -> None:
    """The owner or the course's instructor frees the slot."""
    if booking.user_id != user.id:
        _instructor_of(user, rig)
    db.delete(booking)


def current(db: Session, rig_id: int, now: datetime) -> Booking | None:
    """The booking whose slot holds ``now`` and that no instructor ended."""
    return db.scalar(select(Booking).where(Booking.rig_id == rig_id, Booking.starts_at <= now,
                                           Booking.ends_at > now, Booking.ended_at.is_(None)))


def preempt(db: Session, user: User, rig: HardwareRig) -> Booking | None:
    """End the current booking now; the slot stays closed to students."""
    _instructor_of(user, rig)
    booking = current(db, rig.id, utcnow())
    if booking is not None:
        booking.ended_at = utcnow()
    return booking


def upcoming_of(db: Session, user_id: int, now: datetime) -> list[Booking]:
    """A user's bookings that are on now or to come, soonest first."""
    return list(db.scalars(select(Booking).where(Booking.user_id == user_id, Booking.ends_at > now,
                                                 Booking.ended_at.is_(None)).order_by(Booking.starts_at)))


def usernames(db: Session, ids: set[int]) -> dict[int, str]:
    if not ids:
        return {}
    return {uid: name for uid, name in db.execute(select(User.id, User.username).where(User.id.in_(ids)))}


def bind(database: Any, rig_id: int, user: User) -> HardwareBinding:
    """The rig and ``user``'s booking on now, for a session to run on it; the 4xx that refuses otherwise."""
    with database.session() as db:
        rig = get_rig(db, rig_id, user)
        now = utcnow()
        booking = current(db, rig.id, now)
        if booking is None or booking.user_id != user.id:
            mine = next((b for b in upcoming_of(db, user.id, now) if b.rig_id == rig.id), None)
            later = (f" Your next slot starts at {as_utc(mine.starts_at):%H:%M} UTC." if mine else
                     " Book a slot of it first.")
            taken = " Someone else has booked the slot that is on now." if booking is not None else ""
            raise Conflict(f"You have no booking of {rig.name} now.{taken}{later}", field="hardware",
                           code="not_booked")
        return HardwareBinding(rig.id, rig.name, rig.address, booking.id, as_utc(booking.ends_at))
