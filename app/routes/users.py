"""Course members, for instructors."""

from __future__ import annotations

from fastapi import APIRouter
from sqlalchemy import select

from .. import bootstrap
from ..deps import DbSession, Instructor
from ..errors import Forbidden
from ..models import User
from ..schemas import UserCreate, UserPublic, UsersPublic

router = APIRouter(prefix="/users", tags=["users"])


@router.get("", response_model=UsersPublic)
def list_users(user: Instructor, db: DbSession) -> UsersPublic:
    """The members of the instructor's course."""
    if user.course_id is None:
        return UsersPublic(data=[UserPublic.of(user)], count=1)
    members = db.scalars(select(User).where(User.course_id == user.course_id).order_by(User.username)).all()
    return UsersPublic(data=[UserPublic.of(m) for m in members], count=len(members))


@router.post("", response_model=UserPublic, status_code=201)
def create_user(body: UserCreate, user: Instructor, db: DbSession) -> UserPublic:
    """Add a student to the instructor's course."""
    if body.role != "student":
        raise Forbidden("Instructors add students; add instructors with `dynolab user add`.", field="role")
    if user.course_name is None:
        raise Forbidden("You have no course to add students to.")
    created = bootstrap.add_user(db, body.username, body.password, "student", user.course_name)
    return UserPublic.of(created)
