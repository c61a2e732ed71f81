"""The tables: courses, users, their login tokens, failed-login counters, and live-session records.

The schema is made by the Alembic migrations in ``app/migrations``; a change
here needs a migration there (a test compares the two).
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

from sqlalchemy import JSON, BigInteger, DateTime, Float, ForeignKey, Integer, String, Text
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship

ROLES = ("student", "instructor")


def utcnow() -> datetime:
    return datetime.now(UTC)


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
