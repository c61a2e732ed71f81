"""What the API accepts and returns: XCreate / XUpdate / XPublic per resource.

A session's setup sections (controller, reference, load, sensors) depend on
its rig; ``GET /api/v1/rigs`` gives each rig's schema and defaults, and
docs/api.md documents them field by field.
"""

from __future__ import annotations

import unicodedata
from datetime import UTC, datetime
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, field_validator

from .live.engines import RIGS

USERNAME_PATTERN = r"^[A-Za-z0-9_.@-]{1,64}$"

Section = dict[str, Any]


def _single_line(value: str) -> str:
    # Control characters (newline, tab, escape, ...) would forge lines in the CSV preamble and the page.
    bad = next((c for c in value if unicodedata.category(c) in ("Cc", "Zl", "Zp")), None)
    if bad is not None:
        raise ValueError(f"a session name is one line of text: no control characters (found U+{ord(bad):04X})")
    return value


SessionName = Annotated[str, AfterValidator(_single_line)]


class StrictModel(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class UserPublic(BaseModel):
    id: int
    username: str
    role: Literal["student", "instructor"]
    course: str | None = None

    @classmethod
    def of(cls, user: Any) -> UserPublic:
        return cls(id=user.id, username=user.username, role=user.role, course=user.course_name)


class UsersPublic(BaseModel):
    data: list[UserPublic]
    count: int


class UserCreate(StrictModel):
    username: str = Field(pattern=USERNAME_PATTERN)
    password: str = Field(min_length=8, max_length=256)
    role: Literal["student", "instructor"] = "student"


class LoginRequest(StrictModel):
    username: str = Field(min_length=1, max_length=64)
    password: str = Field(min_length=1, max_length=256)


class LoginPublic(BaseModel):
    user: UserPublic
    csrf_token: str = Field(description="Send it back as the X-CSRF-Token header on POST, PATCH and DELETE.")


class TokenPublic(BaseModel):
    """OAuth2 token response (RFC 6749 names; ``expires_in`` is in seconds)."""

    access_token: str
    token_type: Literal["bearer"] = "bearer"
    expires_in: int


_SETUP_DOC = "Merged into the rig's defaults; see GET /api/v1/rigs for the fields of each rig."


class SessionSetupFields(StrictModel):
    sample_period_s: float | None = Field(None, gt=0, le=0.1, description="Control period (s).")
    controller: Section | None = Field(None, description="Control law and gains. " + _SETUP_DOC)
    reference: Section | None = Field(None, description="Reference waveform. " + _SETUP_DOC)
    load: Section | None = Field(None, description="Brake / load profile. " + _SETUP_DOC)
    sensors: Section | None = Field(None, description="Sensor options. " + _SETUP_DOC)

    def sections(self) -> dict[str, Any]:
        return self.model_dump(include={"sample_period_s", "controller", "reference", "load", "sensors"},
                               exclude_unset=True, exclude_none=True)


class SessionCreate(SessionSetupFields):
    rig: Literal[RIGS]  # type: ignore[valid-type]
    name: SessionName = Field("", max_length=100)
    run: bool = Field(False, description="Start the rig at once.")


class SessionUpdate(SessionSetupFields):
    """Fields sent are changed (nested sections are merged); ``action`` is applied after them."""

    name: SessionName | None = Field(None, max_length=100)
    action: Literal["run", "stop", "reset"] | None = None


class OwnerPublic(BaseModel):
    id: int
    username: str


class SessionPublic(BaseModel):
    id: str
    name: str
    rig: str
    owner: OwnerPublic
    course: str | None
    status: Literal["running", "stopped", "faulted"]
    message: str
    created_at: datetime
    updated_at: datetime
    sample_period_s: float
    controller: Section
    reference: Section
    load: Section
    sensors: Section
    samples: int = Field(description="Samples recorded so far (indices 0..samples-1).")
    t_s: float | None = Field(description="The rig's time at the newest sample (s).")
    seed: int = Field(description="Seed of the rig's sensor noise.")
    columns: list[str]
    units: dict[str, str]
    watchers: int = Field(description="Streams connected now.")

    @field_validator("created_at", "updated_at")
    @classmethod
    def _utc(cls, value: datetime) -> datetime:
        return value if value.tzinfo is not None else value.replace(tzinfo=UTC)

    @classmethod
    def of(cls, s: Any) -> SessionPublic:
        setup = s.setup.model_dump(mode="json")
        return cls(id=s.id, name=s.name, rig=s.rig, owner=OwnerPublic(id=s.owner_id, username=s.owner_name),
                   course=s.course_name, status=s.status, message=s.message, created_at=s.created_at,
                   updated_at=s.updated_at, sample_period_s=s.sample_period_s,
                   controller=setup.get("controller", {}), reference=setup.get("reference", {}),
                   load=setup.get("load", {}), sensors=setup.get("sensors", {}), samples=s.samples, t_s=s.t_s,
                   seed=s.seed, columns=list(s.columns), units=s.units, watchers=s.subscribers)


class SessionsPublic(BaseModel):
    data: list[SessionPublic]
    count: int


class RigPublic(BaseModel):
    rig: str
    available: bool
    reason: str | None = None
    columns: list[str] = []
    units: dict[str, str] = {}
    defaults: dict[str, Any] = {}
    setup_schema: dict[str, Any] = Field({}, description="JSON Schema of the rig's setup sections.")


class RigsPublic(BaseModel):
    data: list[RigPublic]
    count: int
