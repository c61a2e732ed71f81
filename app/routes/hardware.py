"""Registered hardware rigs: register, list, delete, e-stop, pre-empt; their slots and bookings.

Instructors of the course do everything; students see the course's rigs
(never a board's address), their slots, and book and cancel their own.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
from typing import Annotated

from fastapi import APIRouter, Path, Query, Request

from ..deps import CurrentUser, Live, SettingsDep
from ..errors import Forbidden
from ..hardware_rigs import service
from ..hardware_rigs.schemas import (
    BookingCreate,
    BookingPublic,
    HardwareRigCreate,
    HardwareRigPublic,
    HardwareRigsPublic,
    LinkPublic,
    SlotPublic,
    SlotsPublic,
)
from ..live.hardware import HardwareBinding
from ..live.manager import LiveManager
from ..models import Booking, HardwareRig, User, utcnow
from ..settings import Settings

router = APIRouter(prefix="/hardware", tags=["hardware rigs"])

#: Ids are database integers: a path outside them is a 422, not an overflow in the driver.
RigId = Annotated[int, Path(ge=1, le=2**31 - 1)]
BookingId = Annotated[int, Path(ge=1, le=2**31 - 1)]


def _booking(b: Booking, rig: HardwareRig, user: User, names: dict[int, str]) -> BookingPublic:
    shown = b.user_id == user.id or (user.is_instructor and user.course_id == rig.course_id)
    return BookingPublic(id=b.id, rig_id=rig.id, rig_name=rig.name, starts_at=b.starts_at, ends_at=b.ends_at,
                         ended_at=b.ended_at, user=names.get(b.user_id) if shown else None,
                         mine=b.user_id == user.id)


def _public(db, rig: HardwareRig, user: User, live: LiveManager, settings: Settings) -> HardwareRigPublic:
    now = utcnow()
    current = service.current(db, rig.id, now)
    mine = [b for b in service.upcoming_of(db, user.id, now) if b.rig_id == rig.id]
    names = service.usernames(db, {b.user_id for b in [*mine, *([current] if current else [])]})
    holder = live.runner.rig_session(rig.id)
    teacher = user.is_instructor
    # While a session drives it, its board's link now; otherwise as the last session left it.
    link = holder.link if holder is not None and holder.link else live.runner.boards.rig_links.get(rig.id)
    return HardwareRigPublic(id=rig.id, name=rig.name, kind=rig.kind, address=rig.address if teacher else None,
                             in_use=holder is not None, session=holder.id if holder and teacher else None,
                             link=LinkPublic(**link) if link and teacher else None,
                             current=_booking(current, rig, user, names) if current else None,
                             mine=[_booking(b, rig, user, names) for b in mine], slot_s=settings.rig_slot_s)


def _in_db(request: Request, fn, *args, lock: threading.Lock | None = None):
    """Run ``fn(db, *args)`` in one committed database session on a worker thread (holding ``lock`` from
    before the first read to after the commit, when given)."""
    def run():
        with lock or contextlib.nullcontext(), request.app.state.db.session() as db:
            return fn(db, *args)
    return asyncio.to_thread(run)


#: Bookings one at a time: a student's count of slots held and the new one's insert must not interleave
#: with another request of theirs, or six at once win three of a limit of two (the slot itself is one
#: owner's by a unique constraint; the count has none). Bookings are rare: one lock is enough.
_booking_lock = threading.Lock()


@router.get("", response_model=HardwareRigsPublic)
async def list_hardware(request: Request, user: CurrentUser, live: Live, settings: SettingsDep) -> HardwareRigsPublic:
    """The course's hardware rigs: in use or not, the slot on now, your bookings; for instructors also the
    address and the board link (state, fault, jitter, missed deadlines)."""
    def read(db):
        return [_public(db, r, user, live, settings) for r in service.rigs_of(db, user)]
    data = await _in_db(request, read)
    return HardwareRigsPublic(data=data, count=len(data))


@router.post("", response_model=HardwareRigPublic, status_code=201)
async def register_hardware(body: HardwareRigCreate, request: Request, user: CurrentUser, live: Live,
                            settings: SettingsDep) -> HardwareRigPublic:
    """Register a rig for your course (instructors): its name, kind and board address."""
    def write(db):
        rig = service.register(db, user, body.name, body.kind, body.address, settings.rig_allowed_addresses)
        db.flush()
        return _public(db, rig, user, live, settings)
    return await _in_db(request, write)


@router.get("/{rig_id}", response_model=HardwareRigPublic)
async def read_hardware(rig_id: RigId, request: Request, user: CurrentUser, live: Live,
                        settings: SettingsDep) -> HardwareRigPublic:
    """One rig of your course."""
    return await _in_db(request, lambda db: _public(db, service.get_rig(db, rig_id, user), user, live, settings))


@router.delete("/{rig_id}", status_code=204)
async def delete_hardware(rig_id: RigId, request: Request, user: CurrentUser, live: Live) -> None:
    """Unregister a rig (instructors): a session driving it stops first; its bookings go."""
    await _binding(request, rig_id, user)  # who asks, before anything stops
    await live.runner.end_rig_use(rig_id, "Stopped: your instructor removed this rig; the recording is kept.",
                           event="removed", removed=True)

    def remove(db):
        service.remove(db, user, service.get_rig(db, rig_id, user))
    await _in_db(request, remove)


async def _binding(request: Request, rig_id: int, user: User) -> HardwareBinding:
    def read(db):
        rig = service.get_rig(db, rig_id, user)
        if not user.is_instructor or user.course_id != rig.course_id:
            raise Forbidden("Only an instructor of this rig's course may do this.")
        return HardwareBinding(rig.id, rig.name, rig.address)
    return await _in_db(request, read)


@router.post("/{rig_id}/estop", response_model=HardwareRigPublic)
async def estop_hardware(rig_id: RigId, request: Request, user: CurrentUser, live: Live,
                         settings: SettingsDep) -> HardwareRigPublic:
    """Emergency stop (instructors): motor off, brake released, the session driving it stopped."""
    binding = await _binding(request, rig_id, user)
    await live.runner.estop_rig(rig_id, binding, f"Emergency stop by your instructor ({user.username}): the motor is "
                                          f"off and the brake released. The recording is kept.")
    return await read_hardware(rig_id, request, user, live, settings)


@router.post("/{rig_id}/preempt", response_model=HardwareRigPublic)
async def preempt_hardware(rig_id: RigId, request: Request, user: CurrentUser, live: Live,
                           settings: SettingsDep) -> HardwareRigPublic:
    """End the booking that is on now (instructors): its session stops safely with a message to the student."""
    await _binding(request, rig_id, user)
    await _in_db(request, lambda db: service.preempt(db, user, service.get_rig(db, rig_id, user)))
    await live.runner.end_rig_use(rig_id, f"Your instructor ({user.username}) ended your booking of this rig early: "
                                   f"the rig is stopped (motor off, brake released) and your recording is kept.")
    return await read_hardware(rig_id, request, user, live, settings)


@router.get("/{rig_id}/slots", response_model=SlotsPublic)
async def list_slots(rig_id: RigId, request: Request, user: CurrentUser, settings: SettingsDep,
                     hours: Annotated[float, Query(gt=0, le=24 * 14)] = 12.0) -> SlotsPublic:
    """The rig's slots from the one on now to ``hours`` ahead: free, booked, yours, or ended early."""
    def read(db):
        rig = service.get_rig(db, rig_id, user)
        span_s = min(hours * 3600.0, settings.rig_booking_horizon_s)
        slots = service.slots(db, rig, utcnow(), span_s, settings.rig_slot_s)
        teacher = user.is_instructor
        names = service.usernames(db, {s.booking.user_id for s in slots if s.booking}) if teacher else {}
        out = []
        for s in slots:
            b = s.booking
            status = "free" if b is None else "ended" if b.ended_at is not None else \
                "yours" if b.user_id == user.id else "booked"
            out.append(SlotPublic(starts_at=s.starts_at, ends_at=s.ends_at, status=status,
                                  booking=b.id if b is not None and (teacher or b.user_id == user.id) else None,
                                  user=names.get(b.user_id) if b is not None and teacher else None))
        return SlotsPublic(rig_id=rig.id, slot_s=settings.rig_slot_s, data=out, count=len(out))
    return await _in_db(request, read)


@router.post("/{rig_id}/bookings", response_model=BookingPublic, status_code=201)
async def book_slot(rig_id: RigId, body: BookingCreate, request: Request, user: CurrentUser,
                    settings: SettingsDep) -> BookingPublic:
    """Book a free slot for yourself; an instructor may name a student (and give a pre-empted slot's rest)."""
    def write(db):
        rig = service.get_rig(db, rig_id, user)
        b = service.book(db, user, rig, body.starts_at, body.student, settings.rig_slot_s,
                         settings.rig_booking_horizon_s, settings.rig_bookings_per_student)
        db.flush()
        return _booking(b, rig, user, service.usernames(db, {b.user_id}))
    return await _in_db(request, write, lock=_booking_lock)


@router.delete("/{rig_id}/bookings/{booking_id}", status_code=204)
async def cancel_booking(rig_id: RigId, booking_id: BookingId, request: Request, user: CurrentUser, live: Live) -> None:
    """Cancel a booking (yours, or any of the course's for its instructor); a session it lets run stops."""
    def write(db):
        rig = service.get_rig(db, rig_id, user)
        b = service.booking_of(db, rig, booking_id)
        service.cancel(db, user, rig, b)
        return b.id
    cancelled = await _in_db(request, write)
    await live.runner.end_rig_use(rig_id, "Stopped: the booking that let this session drive the rig was cancelled; the "
                                   "rig is stopped and your recording is kept.", event="booking_end", booking=cancelled)
