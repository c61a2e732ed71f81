"""Course members, for instructors: add, list, give a new password, take off the course."""

from __future__ import annotations

from fastapi import APIRouter, Response
from sqlalchemy import delete, select

from .. import bootstrap, security
from ..deps import DbSession, Instructor
from ..errors import Forbidden, NotFound
from ..models import AuthToken, User, utcnow
from ..schemas import MemberPublic, PasswordReset, UserCreate, UserPublic, UsersPublic

router = APIRouter(prefix="/users", tags=["users"])


@router.get("", response_model=UsersPublic)
def list_users(user: Instructor, db: DbSession) -> UsersPublic:
    """The members of the instructor's course, those taken off it marked with when."""
    if user.course_id is None:
        return UsersPublic(data=[MemberPublic.of(user)], count=1)
    members = db.scalars(select(User).where(User.course_id == user.course_id).order_by(User.username)).all()
    return UsersPublic(data=[MemberPublic.of(m) for m in members], count=len(members))


@router.post("", response_model=UserPublic, status_code=201)
def create_user(body: UserCreate, user: Instructor, db: DbSession) -> UserPublic:
    """Add a student to the instructor's course."""
    if body.role != "student":
        raise Forbidden("Instructors add students; add instructors with `dynolab user add`.", field="role")
    if user.course_name is None:
        raise Forbidden("You have no course to add students to.")
    created = bootstrap.add_user(db, body.username, body.password, "student", user.course_name)
    return UserPublic.of(created)


def _student_of(db: DbSession, user: User, username: str) -> User:
    """A student of the instructor's own course; anyone else's is not found (a course is not a directory)."""
    student = db.scalar(select(User).where(User.username == username, User.course_id == user.course_id,
                                           User.role == "student"))
    if user.course_id is None or student is None:
        raise NotFound(f"No student {username!r} in your course.", field="username")
    return student


@router.put("/{username}/password", status_code=204, response_class=Response)
def reset_password(username: str, body: PasswordReset, user: Instructor, db: DbSession) -> Response:
    """Give a student of the course a new password (they forgot theirs); their open logins end."""
    student = _student_of(db, user, username)
    password_hash = security.hash_password(body.password)  # before any write: no row held through the hash
    student.password_hash = password_hash
    db.execute(delete(AuthToken).where(AuthToken.user_id == student.id))
    db.commit()
    return Response(status_code=204)


@router.delete("/{username}", response_model=MemberPublic)
def remove_student(username: str, user: Instructor, db: DbSession) -> MemberPublic:
    """Take a student off the course: they cannot log in and leave the gradebook; their work is kept."""
    student = _student_of(db, user, username)
    if student.removed_at is None:
        student.removed_at = utcnow()
        db.execute(delete(AuthToken).where(AuthToken.user_id == student.id))
        db.commit()
    return MemberPublic.of(student)
