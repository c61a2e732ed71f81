"""Accounts made outside the API: `dynolab user add`, and the demo course of a first start."""

from __future__ import annotations

import re
import secrets
from pathlib import Path
from typing import Any

from sqlalchemy import func, select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from .errors import Conflict, InvalidInput
from .files import write_private
from .models import ROLES, Course, User
from .security import hash_password

USERNAME = re.compile(r"^[A-Za-z0-9_.@-]{1,64}$")
MIN_PASSWORD = 8
DEMO_COURSE = "demo"
DEMO_FILE = "demo-accounts.txt"


def add_user(db: Session, username: str, password: str, role: str, course: str | None = None) -> User:
    """Create a user (and the course, if new); raises Conflict if the name is taken.

    The database's unique index decides, so two requests adding one name at
    once get one 201 and one 409. The password is hashed before any query:
    no connection is held through the hash.
    """
    if not USERNAME.match(username):
        raise InvalidInput("username may have 1–64 letters, digits and . _ @ -", field="username")
    if role not in ROLES:
        raise InvalidInput(f"role must be one of {', '.join(ROLES)}", field="role")
    if len(password) < MIN_PASSWORD:
        raise InvalidInput(f"password must have at least {MIN_PASSWORD} characters", field="password")
    password_hash = hash_password(password)
    taken = Conflict(f"There is already a user {username!r}.", field="username")
    if db.scalar(select(User).where(User.username == username)) is not None:
        raise taken
    course_row = _course(db, course) if course else None
    user = User(username=username, password_hash=password_hash, role=role,
                course_id=course_row.id if course_row else None)
    try:
        with db.begin_nested():
            db.add(user)
    except IntegrityError:
        raise taken from None
    db.refresh(user)
    return user


def _course(db: Session, name: str) -> Course:
    """The course ``name``, made if new (by whichever of two concurrent callers gets there first)."""
    row = db.scalar(select(Course).where(Course.name == name))
    if row is not None:
        return row
    try:
        with db.begin_nested():
            row = Course(name=name)
            db.add(row)
    except IntegrityError:
        row = db.scalar(select(Course).where(Course.name == name))
        if row is None:
            raise
    return row


def ensure_demo(db: Session, data_dir: Path) -> dict[str, str] | None:
    """On a server with no users yet: a demo course, one instructor, one student.

    Returns their passwords (also written, readable by the owner only, to
    ``data_dir/demo-accounts.txt``), or None if there were users already.
    """
    if db.scalar(select(func.count()).select_from(User)):
        return None
    accounts = {"instructor": secrets.token_urlsafe(9), "student": secrets.token_urlsafe(9)}
    for name, password in accounts.items():
        add_user(db, name, password, name, DEMO_COURSE)
    demo = db.scalar(select(Course).where(Course.name == DEMO_COURSE))
    if demo is not None:
        from .grading.sheets import ensure_builtins

        ensure_builtins(db)
        publish_builtins(db, demo)  # the six built-in labs, ready to work on first start
    write_private(data_dir / DEMO_FILE, "".join(f"{name} {password}\n" for name, password in accounts.items()))
    return accounts


def ensure_labs(database: Any) -> None:
    """The built-in labs stored, and published to the demo course the first time it exists without them."""
    from .grading.sheets import ensure_builtins

    with database.session() as db:
        added = ensure_builtins(db)
        course = db.scalar(select(Course).where(Course.name == DEMO_COURSE))
        if course is not None:
            publish_builtins(db, course, added)


def publish_builtins(db: Session, course: Course, lab_ids: list[str] | None = None) -> None:
    """Publish the built-in labs (``lab_ids``: those; default all) to ``course``, no deadline."""
    import labs

    from .models import Publication, utcnow

    ids = lab_ids if lab_ids is not None else [s.id for s in labs.builtin_sheets()]
    have = set(db.scalars(select(Publication.lab_id).where(Publication.course_id == course.id)))
    for lab_id in ids:
        if lab_id not in have:
            db.add(Publication(lab_id=lab_id, course_id=course.id, published_at=utcnow()))
    db.flush()


def demo_message(accounts: dict[str, str], url: str, data_dir: Path) -> str:
    lines = [f"DynoLab: first start, so a demo course {DEMO_COURSE!r} was created.",
             f"  Open {url} and log in as one of:"]
    lines += [f"    {name:<11} password {password}" for name, password in accounts.items()]
    lines += [f"  (saved in {data_dir / DEMO_FILE}; add accounts with "
              "`dynolab user add NAME --role student --course C`, password on stdin)"]
    return "\n".join(lines)
