"""What the API accepts and returns: XCreate / XUpdate / XPublic per resource.

A session's ``setup`` depends on its rig: its JSON Schema is derived from
sim's declarations of the rig's settings (``FractionalSetup``,
``DynamicSetup`` in the OpenAPI components; ``GET /api/v1/rigs`` gives the
same with defaults, units and slider ranges).
"""

from __future__ import annotations

import re
from datetime import UTC, datetime
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, field_validator

from sandbox import MAX_CODE_BYTES
from sim.rigs import RIGS

from .bootstrap import MIN_PASSWORD, USERNAME

USERNAME_PATTERN = USERNAME.pattern  # the rule add_user applies, published

RigName = Literal[tuple(RIGS)]  # type: ignore[valid-type]  # the registry's names, not typed again


def setup_component(rig: str) -> str:
    """The OpenAPI component holding ``rig``'s setup schema (added by app.openapi)."""
    return f"{rig.capitalize()}Setup"


def _setup_ref(schema: dict[str, Any]) -> None:
    schema.clear()
    schema["anyOf"] = [{"$ref": f"#/components/schemas/{setup_component(r)}"} for r in RIGS]
    schema["description"] = ("Settings by path, nested (e.g. {\"controller\": {\"pid\": {\"kp\": 2}}}) or by "
                             "the whole path ({\"controller.pid.kp\": 2}), any part of the rig's setup; merged over "
                             "the current setup (the defaults for a new session). "
                             "Each number's valid range, unit and default are in the schema of the rig's setup.")


def _setup_field(description: str | None = None) -> Any:
    return Field(None, json_schema_extra=_setup_ref, description=description)


#: Control characters (newline, tab, escape, ...: Unicode's Cc, Zl, Zp) would forge lines in the CSV preamble
#: and the page. One regex class (escapes both Python's re and JSON Schema's ECMA regex read) is the validator's
#: rule and the pattern the OpenAPI document publishes, so a name the schema admits is a name the API takes.
_CONTROL_CHARS = r"\u0000-\u001f\u007f-\u009f\u2028\u2029"
_CONTROL = re.compile(f"[{_CONTROL_CHARS}]")


def _single_line(value: str) -> str:
    bad = _CONTROL.search(value)
    if bad is not None:
        raise ValueError(f"a session name is one line of text: no control characters (found U+{ord(bad[0]):04X})")
    return value


#: The friendly message is the validator's; the pattern is only published (pydantic's would say it less well).
SessionName = Annotated[str, AfterValidator(_single_line),
                        Field(json_schema_extra={"pattern": f"^[^{_CONTROL_CHARS}]*$"})]


#: The longest controller source accepted, in characters (sandbox.MAX_CODE_BYTES is the byte limit).
MAX_CODE_CHARS = MAX_CODE_BYTES
#: The OpenAPI string format of a controller's source: Python defining ``Controller`` (reset(params), step(t, m)).
CONTROLLER_FORMAT = "dynolab-controller"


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


class MemberPublic(UserPublic):
    """A course member as the roster shows them."""

    removed_at: datetime | None = Field(None, description="When the student was taken off the course (they "
                                        "cannot log in; their grades are kept); null while a member.")

    @classmethod
    def of(cls, user: Any) -> MemberPublic:
        removed = user.removed_at
        return cls(id=user.id, username=user.username, role=user.role, course=user.course_name,
                   removed_at=removed if removed is None or removed.tzinfo else removed.replace(tzinfo=UTC))


class UsersPublic(BaseModel):
    data: list[MemberPublic]
    count: int


class UserCreate(StrictModel):
    username: str = Field(pattern=USERNAME_PATTERN)
    password: str = Field(min_length=MIN_PASSWORD, max_length=256)
    role: Literal["student", "instructor"] = "student"


class PasswordReset(StrictModel):
    password: str = Field(min_length=MIN_PASSWORD, max_length=256, description="The student's new password (give it to "
                          "them); their open logins end.")


class LoginRequest(StrictModel):
    username: str = Field(min_length=1, max_length=64)
    password: str = Field(min_length=1, max_length=256)


class LoginPublic(BaseModel):
    user: UserPublic
    csrf_token: str = Field(description="Send it back as the X-CSRF-Token header on POST, PATCH and DELETE.")


class TicketPublic(BaseModel):
    """A one-use WebSocket ticket: ``?ticket=`` on the socket's URL, within ``expires_in`` seconds."""

    ticket: str
    expires_in: float


class TokenPublic(BaseModel):
    """OAuth2 token response (RFC 6749 names; ``expires_in`` is in seconds)."""

    access_token: str
    token_type: Literal["bearer"] = "bearer"
    expires_in: int
    device_token: str = Field(description="Send it with the next logins (form field `device_token` or header "
                              "`X-Device-Token`): they skip the queue and limits anonymous logins wait in.")


class SessionCreate(StrictModel):
    rig: RigName  # type: ignore[valid-type]
    name: SessionName = Field("", max_length=100)
    setup: dict[str, Any] | None = _setup_field()
    run: bool = Field(False, description="Start the rig at once.")
    lab: str | None = Field(None, max_length=64, description="Open the session for this lab: the setup starts "
                            "from your variant and the settings the lab fixes cannot be changed.")
    hardware: int | None = Field(None, ge=1, le=2**31 - 1, description="Run it on this registered hardware rig (GET "
                                 "/hardware), in a slot you have booked; null: the simulator.")
    recording: bool | None = Field(None, description="Write the rig's samples to disk while it runs; null: a lab "
                                   "session records (its tasks read the recording), a bench session not until "
                                   "asked (PATCH recording: true).")


class SessionUpdate(StrictModel):
    """Fields sent are changed (``setup`` is merged over the current one); ``action`` is applied after them."""

    name: SessionName | None = Field(None, max_length=100)
    setup: dict[str, Any] | None = _setup_field()
    action: Literal["run", "stop", "reset"] | None = None
    recording: bool | None = Field(None, description="Record (true) or stop recording (false) from the next "
                                   "samples on; the rig and its plots go on either way.")


class StoragePublic(BaseModel):
    used_bytes: int = Field(description="Recorded samples your sessions keep on the server's disk.")
    quota_bytes: int | None = Field(description="The most a student's recordings may take; null: no quota.")
    disk_ok: bool = Field(description="False while the server's disk is (nearly) full and no rig may start.")
    recording_bytes_per_s: float = Field(description="How fast your running, recording sessions fill the disk "
                                         "(B/s; 0: none records).")
    minutes_left: float | None = Field(description="Minutes of recording at that rate until your quota is "
                                       "reached (min); null: nothing records, or no quota.")


class OwnerPublic(BaseModel):
    id: int
    username: str


class HardwareRef(BaseModel):
    id: int
    name: str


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
    sample_period_s: float = Field(description="The rig's control period, rig.sample_period_s (s).")
    setup: dict[str, Any] = Field(json_schema_extra=_setup_ref)
    samples: int = Field(description="Samples the rig has made so far (indices 0..samples-1), recorded or not.")
    recording: bool = Field(description="The rig writes its samples to disk (Record is on).")
    recorded_samples: int = Field(description="Samples written to disk: those of the stretches Record was on.")
    recorded_bytes: int = Field(description="What the recording takes on disk (B).")
    recorded_columns: list[str] = Field(description="The columns the recording keeps (the CSV's to choose from).")
    recording_bytes_per_s: float = Field(description="What recording takes on disk per second of running (B/s): "
                                         "8 B × recorded columns / sample period.")
    t_s: float | None = Field(description="The rig's time at the newest sample (s).")
    seed: int = Field(description="Seed of the rig's sensor noise.")
    columns: list[str]
    units: dict[str, str]
    watchers: int = Field(description="Streams connected now.")
    lab: str | None = Field(None, description="The lab this session was opened for, if any.")
    hardware: HardwareRef | None = Field(None, description="The hardware rig it drives (null: the simulator).")
    link: dict[str, Any] | None = Field(None, description="A hardware rig's board link as last measured: state, "
                                        "fault, jitter_p50_s, jitter_p99_s (s), missed_deadlines.")
    unmeasured: list[str] = Field([], description="Columns this rig cannot measure, NaN in its samples and CSV (a "
                                  "hardware rig's true θ and ω, brake torque, …); [] on the simulator.")

    @field_validator("created_at", "updated_at")
    @classmethod
    def _utc(cls, value: datetime) -> datetime:
        return value if value.tzinfo is not None else value.replace(tzinfo=UTC)

    @classmethod
    def of(cls, s: Any, viewer: Any = None) -> SessionPublic:
        """``viewer`` a student: a lab session's own (randomised) parameters are null, as the sheet asks."""
        from .live.hardware import unmeasured_columns
        student = viewer is not None and viewer.role == "student"
        return cls(id=s.id, name=s.name, rig=s.rig, owner=OwnerPublic(id=s.owner_id, username=s.owner_name),
                   course=s.course_name, status=s.status, message=s.message, created_at=s.created_at,
                   updated_at=s.updated_at, sample_period_s=s.sample_period_s, setup=s.setup_json(for_student=student),
                   samples=s.samples, recording=s.recording_on, recorded_samples=s.recording.count,
                   recorded_bytes=s.recording.nbytes, recorded_columns=list(s.recording.columns),
                   recording_bytes_per_s=s.recording_bytes_per_s, t_s=s.t_s,
                   seed=s.seed, columns=list(s.columns), units=s.units, watchers=s.subscribers,
                   lab=s.lab.lab_id if s.lab else None,
                   hardware=HardwareRef(id=s.hardware.rig_id, name=s.hardware.rig_name) if s.hardware else None,
                   link=s.link, unmeasured=list(unmeasured_columns()) if s.hardware else [])


class SessionsPublic(BaseModel):
    data: list[SessionPublic]
    count: int


class RigPublic(BaseModel):
    rig: str
    name: str = Field(description="The rig in a few words, as the pages name it (title says it in full).")
    title: str
    columns: list[str]
    units: dict[str, str] = Field(description="Each column's unit at the default setup.")
    column_units: dict[str, str] = Field(description="Each column's unit; 'loop unit' follows loop_unit.")
    defaults: dict[str, Any] = Field(description="The default setup, nested.")
    settings: list[dict[str, Any]] = Field(description="Every setting: path, kind, default, unit, valid range "
                                                       "(minimum, maximum, exclusive_*), slider range, label, "
                                                       "description, choices, and when it applies.")
    loop_unit: dict[str, Any] = Field(description="What the unit template {loop} stands for, by rule.")
    setup_schema: dict[str, Any] = Field(description="JSON Schema of the rig's setup.")


class RigsPublic(BaseModel):
    data: list[RigPublic]
    count: int


class ControllerLoad(StrictModel):
    """Your own controller's Python source (a class ``Controller`` with ``reset(params)`` and ``step(t, m)``)."""

    # Python's grammar and the Controller protocol are no JSON Schema's: the format names them, so a client, or a
    # fuzzer with a generator for it, knows other text is refused (422 at its line).
    code: str = Field(min_length=1, max_length=MAX_CODE_CHARS, json_schema_extra={"format": CONTROLLER_FORMAT},
                      description="The source; it runs in a sandbox, reads the rig's sensors and returns volts.")
    run: bool = Field(False, description="Run the rig with it at once (it starts at rest either way).")


class ControllerPublic(BaseModel):
    active: bool = Field(description="Whether your code drives the rig (false: the rig's built-in law).")
    code: str | None = None
    output: str = Field("", description="What your code printed (capped).")
    fault: dict[str, Any] | None = Field(None, description="Why your code stopped the rig (kind, message, line, "
                                         "traceback of your own code), if it did.")
