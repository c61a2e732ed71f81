"""Accounts made outside the API: `dynolab user add`, and the demo course of a first start."""

from __future__ import annotations

import re
import secrets
from pathlib import Path

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from .errors import Conflict, InvalidInput
from .models import ROLES, Course, User
from .security import hash_password

USERNAME = re.compile(r"^[A-Za-z0-9_.@-]{1,64}$")
MIN_PASSWORD = 8
DEMO_COURSE = "demo"
DEMO_FILE = "demo-accounts.txt"


def add_user(db: Session, username: str, password: str, role: str, course: str | None = None) -> User:
    """Create a user (and the course, if new); raises Conflict if the name is taken."""
    if not USERNAME.match(username):
        raise InvalidInput("username may have 1–64 letters, digits and . _ @ -", field="username")
    if role not in ROLES:
        raise InvalidInput(f"role must be one of {', '.join(ROLES)}", field="role")
    if len(password) < MIN_PASSWORD:
        raise InvalidInput(f"password must have at least {MIN_PASSWORD} characters", field="password")
    if db.scalar(select(User).where(User.username == username)) is not None:
        raise Conflict(f"There is already a user {username!r}.", field="username")
    course_row = None
    if course:
        course_row = db.scalar(select(Course).where(Course.name == course))
        if course_row is None:
            course_row = Course(name=course)
            db.add(course_row)
            db.flush()
    user = User(username=username, password_hash=hash_password(password), role=role,
                course_id=course_row.id if course_row else None)
    db.add(user)
    db.flush()
    db.refresh(user)
    return user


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
    path = data_dir / DEMO_FILE
    path.touch(mode=0o600)
    path.write_text("".join(f"{name} {password}\n" for name, password in accounts.items()))
    return accounts


def demo_message(accounts: dict[str, str], url: str, data_dir: Path) -> str:
    lines = [f"DynoLab: first start, so a demo course {DEMO_COURSE!r} was created.",
             f"  Open {url} and log in as one of:"]
    lines += [f"    {name:<11} password {password}" for name, password in accounts.items()]
    lines += [f"  (saved in {data_dir / DEMO_FILE}; add accounts with "
              "`dynolab user add NAME --role student --course C`, password on stdin)"]
    return "\n".join(lines)
