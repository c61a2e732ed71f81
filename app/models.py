"""The tables: courses, users, login tokens, failed-login counters, live sessions, labs and their grading,
registered hardware rigs and their bookings.

The schema is made by the Alembic migrations in ``app/migrations``; a change
here needs a migration there (a test compares the two).
"""

from __future__ import annotations

import secrets
from datetime import UTC, datetime
from typing import Any

from sqlalchemy import (
    JSON,
    BigInteger,
    Boolean,
    CheckConstraint,
    DateTime,
    Float,
    ForeignKey,
    Index,
    Integer,
    LargeBinary,
    String,
    Text,
    UniqueConstraint,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship

ROLES = ("student", "instructor")


def utcnow() -> datetime:
    return datetime.now(UTC)


def new_salt() -> str:
    return secrets.token_hex(8)


class Base(DeclarativeBase):
    pass


class Course(Base):
    __tablename__ = "courses"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(100), unique=True)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)


class User(Base):
    __tablename__ = "users"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    username: Mapped[str] = mapped_column(String(64), unique=True, index=True)
    password_hash: Mapped[str] = mapped_column(String(255))
    role: Mapped[str] = mapped_column(String(16))
    course_id: Mapped[int | None] = mapped_column(ForeignKey("courses.id"), nullable=True, index=True)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    #: When an instructor took the student off the course: they cannot log in and leave the gradebook, and
    #: their submissions and grades stay (a removal is not a deletion).
    removed_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True), nullable=True, default=None)

    # Joined: every request needs the course name, and users outlive their DB session.
    course: Mapped[Course | None] = relationship(lazy="joined")

    @property
    def course_name(self) -> str | None:
        return self.course.name if self.course is not None else None

    @property
    def is_instructor(self) -> bool:
        return self.role == "instructor"


class AuthToken(Base):
    """A login: the cookie of a browser or the bearer token of a script.

    Only keyed hashes of the token and of its CSRF token are stored, so a
    copy of the database lets nobody log in or forge a request.
    """

    __tablename__ = "auth_tokens"

    token_hash: Mapped[str] = mapped_column(String(64), primary_key=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    kind: Mapped[str] = mapped_column(String(16))
    csrf_hash: Mapped[str | None] = mapped_column(String(64), nullable=True)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    expires_at: Mapped[datetime] = mapped_column(DateTime(timezone=True))


class WsTicket(Base):
    """A one-use, short-lived pass for one WebSocket, issued to a login.

    A WebSocket from a script cannot always send a header, and a bearer in
    its URL lands in every log and proxy on the way; a ticket there is worth
    nothing once used or after a few seconds. In the database, so any worker
    takes it, and the one ``DELETE … RETURNING`` that consumes it lets only one
    socket in, however many race. Logging out (deleting the login) drops it.
    """

    __tablename__ = "ws_tickets"

    ticket_hash: Mapped[str] = mapped_column(String(64), primary_key=True)
    token_hash: Mapped[str] = mapped_column(ForeignKey("auth_tokens.token_hash", ondelete="CASCADE"), index=True)
    expires_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), index=True)


class LoginFailures(Base):
    """Failed logins of one account or one client address in the current window.

    In the database, not in memory, so the limit holds across workers and
    restarts; rows whose window has passed are swept, so the table stays
    as small as the number of keys failing right now.
    """

    __tablename__ = "login_failures"

    key: Mapped[str] = mapped_column(String(120), primary_key=True)  # "user:NAME" or "addr:IP"
    window_start_s: Mapped[float] = mapped_column(Float, index=True)  # Unix time
    failures: Mapped[int] = mapped_column(Integer)


class SessionRecord(Base):
    """A live session's identity and setup; its samples are in its recording file."""

    __tablename__ = "live_sessions"

    id: Mapped[str] = mapped_column(String(32), primary_key=True)
    owner_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    course_id: Mapped[int | None] = mapped_column(ForeignKey("courses.id"), nullable=True, index=True)
    rig: Mapped[str] = mapped_column(String(32))
    name: Mapped[str] = mapped_column(String(100), default="")
    status: Mapped[str] = mapped_column(String(16))
    message: Mapped[str] = mapped_column(Text, default="")
    setup: Mapped[dict[str, Any]] = mapped_column(JSON)
    seed: Mapped[int] = mapped_column(BigInteger)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    #: A session opened for a lab: its setup starts from the student's variant and the sheet's fixes are locked.
    lab_id: Mapped[str | None] = mapped_column(String(64), nullable=True)
    #: A session on a registered hardware rig (null: the simulator).
    hardware_id: Mapped[int | None] = mapped_column(ForeignKey("hardware_rigs.id", ondelete="SET NULL"),
                                                    nullable=True)


class LabSheetRecord(Base):
    """A lab sheet as uploaded (or built in): its Markdown source is the truth, parsed where it is used."""

    __tablename__ = "lab_sheets"

    id: Mapped[str] = mapped_column(String(64), primary_key=True)
    version: Mapped[str] = mapped_column(String(64))
    title: Mapped[str] = mapped_column(String(200))
    rig: Mapped[str] = mapped_column(String(32))
    source: Mapped[str] = mapped_column(Text)
    sha256: Mapped[str] = mapped_column(String(64))
    builtin: Mapped[bool] = mapped_column(Boolean, default=False)
    owner_id: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"), nullable=True)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)


class Publication(Base):
    """A lab published to a course, with the course's deadline for it."""

    __tablename__ = "lab_publications"
    __table_args__ = (UniqueConstraint("lab_id", "course_id", name="uq_lab_publications_lab_course"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    lab_id: Mapped[str] = mapped_column(ForeignKey("lab_sheets.id", ondelete="CASCADE"), index=True)
    course_id: Mapped[int] = mapped_column(ForeignKey("courses.id", ondelete="CASCADE"), index=True)
    deadline: Mapped[datetime | None] = mapped_column(DateTime(timezone=True), nullable=True)
    published_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    #: Part of every variant's keyed draw; a new one (before the first submission) redraws the course's variants.
    variant_salt: Mapped[str] = mapped_column(String(24), default=new_salt)


class VariantRecord(Base):
    """A student's variant of a lab, drawn once and recorded: what their bench runs and the grader knows."""

    __tablename__ = "lab_variants"

    lab_id: Mapped[str] = mapped_column(ForeignKey("lab_sheets.id", ondelete="CASCADE"), primary_key=True)
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), primary_key=True)
    values: Mapped[dict[str, Any]] = mapped_column(JSON)
    #: What the draw was made under: the publication's variant salt ("unpublished": none). Never a seed of the
    #: draw, which with public code would redraw the values.
    seed: Mapped[str] = mapped_column(String(24))
    publication_id: Mapped[int | None] = mapped_column(ForeignKey("lab_publications.id", ondelete="SET NULL"),
                                                       nullable=True, index=True)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)


SUBMISSION_STATUSES = ("queued", "running", "graded", "error")


class Submission(Base):
    """One submission; the row is the truth of its grading: the queues only say "look at this row"."""

    __tablename__ = "submissions"
    __table_args__ = (
        # A retried POST with the same key finds the first submission instead of spending an attempt.
        UniqueConstraint("user_id", "idempotency_key", name="uq_submissions_user_idempotency_key"),
        # Two concurrent POSTs cannot both take attempt n (the attempt limit holds in the database).
        UniqueConstraint("user_id", "lab_id", "task_id", "attempt", name="uq_submissions_attempt"),
        CheckConstraint("status IN ('queued', 'running', 'graded', 'error')", name="ck_submissions_status"),
        CheckConstraint("score IS NULL OR (score >= 0 AND score <= 1)", name="ck_submissions_score"),
        Index("ix_submissions_status_created", "status", "created_at"),
        Index("ix_submissions_user_lab_task", "user_id", "lab_id", "task_id"),
    )

    id: Mapped[str] = mapped_column(String(32), primary_key=True)
    lab_id: Mapped[str] = mapped_column(ForeignKey("lab_sheets.id", ondelete="CASCADE"))
    task_id: Mapped[str] = mapped_column(String(64))
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"))
    course_id: Mapped[int | None] = mapped_column(ForeignKey("courses.id"), nullable=True, index=True)
    attempt: Mapped[int] = mapped_column(Integer)
    idempotency_key: Mapped[str | None] = mapped_column(String(200), nullable=True)
    answer: Mapped[Any] = mapped_column(JSON)
    #: A recording-window task: the window's samples as the server recorded them (npz), so any worker can grade.
    recording: Mapped[bytes | None] = mapped_column(LargeBinary, nullable=True)
    status: Mapped[str] = mapped_column(String(16), default="queued")
    score: Mapped[float | None] = mapped_column(Float, nullable=True)
    points: Mapped[float | None] = mapped_column(Float, nullable=True)
    max_points: Mapped[float | None] = mapped_column(Float, nullable=True)
    result: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    error: Mapped[str | None] = mapped_column(Text, nullable=True)
    #: "format" when the grader found the answer malformed (no attempt spent), "grader" when it was ours.
    error_kind: Mapped[str | None] = mapped_column(String(16), nullable=True)
    sheet_version: Mapped[str] = mapped_column(String(64))
    sheet_sha256: Mapped[str] = mapped_column(String(64))
    variant: Mapped[dict[str, Any]] = mapped_column(JSON)
    seeds: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    code_version: Mapped[str | None] = mapped_column(String(100), nullable=True)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    started_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True), nullable=True)
    graded_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True), nullable=True)
    lease_until: Mapped[datetime | None] = mapped_column(DateTime(timezone=True), nullable=True)
    worker: Mapped[str | None] = mapped_column(String(100), nullable=True)
    #: How many times a worker claimed it (more than 1: a worker died, or a regrade).
    runs: Mapped[int] = mapped_column(Integer, default=0)
    #: Bumped by a regrade, so a grade written by a run from before it is not taken as the new one.
    generation: Mapped[int] = mapped_column(Integer, default=0)


GRADE_CHANGES = ("override", "regrade")


class GradeOverride(Base):
    """An instructor's change of a grade, with the reason: the audit trail (app.grading.trail).

    ``kind`` "override": the instructor set the points. "regrade": the instructor had it graded again; the
    entry keeps the grade it had (``old_points``), and the new one is posted in ``new_points`` by the run of
    ``generation`` that writes it (null until then). Nothing else edits a row.
    """

    __tablename__ = "grade_overrides"
    __table_args__ = (CheckConstraint("kind IN ('override', 'regrade')", name="ck_grade_overrides_kind"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    submission_id: Mapped[str] = mapped_column(ForeignKey("submissions.id", ondelete="CASCADE"), index=True)
    instructor_id: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"), nullable=True)
    kind: Mapped[str] = mapped_column(String(16), default="override", server_default="override")
    old_points: Mapped[float | None] = mapped_column(Float, nullable=True)
    new_points: Mapped[float | None] = mapped_column(Float, nullable=True)
    #: A regrade: the submission's generation it queued (the run of that generation posts new_points).
    generation: Mapped[int | None] = mapped_column(Integer, nullable=True)
    reason: Mapped[str] = mapped_column(Text)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)


class HardwareRig(Base):
    """A physical rig an instructor registered for their course: its board is at ``address``
    (a serial port path, or ``socket://127.0.0.1:PORT`` for the emulator)."""

    __tablename__ = "hardware_rigs"
    __table_args__ = (UniqueConstraint("course_id", "name", name="uq_hardware_rigs_course_name"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(64))
    kind: Mapped[str] = mapped_column(String(32))
    address: Mapped[str] = mapped_column(String(300))
    course_id: Mapped[int] = mapped_column(ForeignKey("courses.id", ondelete="CASCADE"), index=True)
    created_by: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"), nullable=True)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)


class Booking(Base):
    """One time slot of one rig for one user. The slots are a fixed grid, so the unique
    (rig, start) is the whole of "one owner at a time": two bookings of one slot cannot both commit."""

    __tablename__ = "rig_bookings"
    __table_args__ = (
        UniqueConstraint("rig_id", "starts_at", name="uq_rig_bookings_rig_slot"),
        CheckConstraint("ends_at > starts_at", name="ck_rig_bookings_span"),
        Index("ix_rig_bookings_rig_ends", "rig_id", "ends_at"),
    )

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    rig_id: Mapped[int] = mapped_column(ForeignKey("hardware_rigs.id", ondelete="CASCADE"))
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)
    starts_at: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    ends_at: Mapped[datetime] = mapped_column(DateTime(timezone=True))
    #: Who booked it (the student, or an instructor for them).
    booked_by: Mapped[int | None] = mapped_column(ForeignKey("users.id", ondelete="SET NULL"), nullable=True)
    #: Set when an instructor pre-empted it: the slot stays closed to students, the booking is over.
    ended_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True), nullable=True)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
