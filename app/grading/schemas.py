"""The labs and grading API's bodies: XCreate / XPublic, with the examples the OpenAPI page shows."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, field_validator

from ..schemas import StrictModel

#: The OpenAPI string format of a lab sheet's text.
LAB_SHEET_FORMAT = "dynolab-lab-sheet"

SubmissionStatus = Literal["queued", "running", "graded", "error"]


def _utc(value: datetime) -> datetime:
    # SQLite hands back naive datetimes; every one stored is UTC.
    return value.replace(tzinfo=UTC) if value.tzinfo is None else value


Utc = Annotated[datetime, AfterValidator(_utc)]


class LabUpload(StrictModel):
    """A lab sheet: Markdown with YAML front matter, as ``dynolab lab validate`` reads it."""

    # A lab sheet's rules are no JSON Schema's: the format names them (docs/lab-sheets.md), so a client, or a
    # fuzzer with a generator for it, knows a string that is not a sheet is refused (422 at its line).
    source: str = Field(max_length=200_000, json_schema_extra={"format": LAB_SHEET_FORMAT},
                        description="The sheet's text: a lab sheet (YAML front matter, then Markdown).",
                        examples=["---\nid: my_lab\ntitle: …\nversion: 1\nrig: fractional\n…\n---\n# My lab\n"])


class PublishRequest(StrictModel):
    course: str = Field(max_length=100, examples=["demo"])
    deadline: datetime | None = Field(None, description="ISO 8601 with a time zone; none: no deadline.",
                                      examples=["2027-01-15T17:00:00Z"])

    @field_validator("deadline")
    @classmethod
    def _aware(cls, value: datetime | None) -> datetime | None:
        if value is not None and value.tzinfo is None:
            raise ValueError("give the time zone (e.g. 2027-01-15T17:00:00Z)")
        return value


class RedrawRequest(StrictModel):
    course: str = Field(max_length=100, examples=["demo"], description="Your course, to which the lab is published.")


class RedrawPublic(BaseModel):
    course: str
    lab: str
    discarded: int = Field(description="Variants recorded so far (students who had opened the lab), now drawn anew.")
    sessions_reset: int = Field(0, description="Your students' open sessions of the lab, reset onto their new "
                                              "variants.")


class PublicationPublic(BaseModel):
    course: str
    deadline: Utc | None
    published_at: Utc


class SpecPublic(BaseModel):
    """One number of the task's specification: yours (each student draws their own) — what to meet."""

    name: str
    label: str
    unit: str = Field(description="Its unit (SI unless it says otherwise).")
    value: float | None = Field(description="Your value; null for an instructor, who sees the range.")
    low: float | None = Field(None, description="The range it is drawn from (instructors).")
    high: float | None = None
    choices: list[float] | None = None
    setting: str | None = Field(None, description="The setting of your bench this value is for (set it there "
                                                  "to run what the grader runs).")


class BenchRunPublic(BaseModel):
    """The task's visible run, for your lab bench: set these and it runs what the grader runs (your settings
    apart)."""

    scenario: str = Field(description="The scenario's name, as the grade's plot is captioned.")
    duration_s: float = Field(description="How long the grader runs it, from rest.")
    setup: dict[str, Any] = Field(description="Flat paths → values the run sets (its reference, load, …).")


class TaskPublic(BaseModel):
    id: str
    title: str
    points: float
    kind: Literal["answer", "setup", "recording", "code"]
    submission_schema: dict[str, Any] = Field(description="JSON Schema of the answer this task accepts.")
    attempts: int | None = Field(description="Attempts allowed (null: no limit).")
    attempts_used: int
    attempts_left: int | None
    cooldown_s: float
    next_submission_at: Utc | None = Field(description="When the cooldown lets you submit again.")
    deadline: Utc | None
    feedback: Literal["immediately", "score_only", "after_deadline"]
    specs: list[SpecPublic] = Field(default_factory=list, description="Your specification for this task: numbers "
                                    "drawn for you, to meet (they differ between students).")
    bench: BenchRunPublic | None = Field(None, description="The run the task shows you, to put on your lab bench; "
                                         "null: it has no run (an answer or a recording task).")


class LabSummary(BaseModel):
    id: str
    title: str
    version: str
    rig: str
    builtin: bool
    publications: list[PublicationPublic]


class LabsPublic(BaseModel):
    data: list[LabSummary]
    count: int


class LabPublic(LabSummary):
    markdown: str = Field(description="The sheet's body, Markdown (the page renders it).")
    fixed: dict[str, Any] = Field(description="Settings the lab fixes (flat dotted paths): locked on a lab session.")
    randomised: list[str] = Field(description="Paths whose values are your own variant's, to measure on your "
                                  "bench (the sheet does not reveal them).")
    tasks: list[TaskPublic]


class SubmissionAccepted(BaseModel):
    id: str
    status: SubmissionStatus
    attempt: int | None = Field(description="Which of your attempts at the task this one spends (1, 2, …); null: "
                                "a replay of one that spent none.")
    replayed: bool = Field(False, description="True when an Idempotency-Key found an earlier submission.")

    model_config = ConfigDict(json_schema_extra={"examples": [{"id": "5f0c…", "status": "queued", "attempt": 1,
                                                               "replayed": False}]})


class CheckPublic(BaseModel):
    """One check: what was measured (``value``), what was asked (``target`` or ``low``/``high``), the points."""

    model_config = ConfigDict(extra="allow")  # metric, low, high, unit, scenario: as the grader gives them

    name: str
    value: float | None
    target: Any = None
    points: float
    max_points: float | None = None
    passed: bool
    feedback: str


class OverridePublic(BaseModel):
    points: float
    old_points: float | None
    reason: str
    by: str | None
    at: Utc


class SentValue(BaseModel):
    """One number (or choice, or setting) of what was sent, with its unit from the task's schema."""

    name: str = Field(description="The answer field's name, or the setting's dotted path.")
    label: str = ""
    value: Any
    unit: str = ""


class SentWindow(BaseModel):
    """A recording window as it was filed: the samples named, and the times the server read at them."""

    session_id: str
    from_index: int
    to_index: int
    start_s: float | None = None
    end_s: float | None = None


class SentPublic(BaseModel):
    """What the submission sent, as it was stored: shown to its student and the course's instructors only."""

    kind: Literal["answer", "setup", "recording", "code"] | None = Field(
        None, description="The task's kind; null when the task is no longer in its sheet (then only ``raw``).")
    values: list[SentValue] = Field(default_factory=list, description="Answer fields, or the setup's settings "
                                    "(flat paths), each with its unit.")
    code: str | None = Field(None, description="Code tasks: the controller's source.")
    window: SentWindow | None = Field(None, description="Recording tasks: the window of the session's recording.")
    raw: Any = Field(None, description="The answer exactly as stored.")


class GradeChangePublic(BaseModel):
    """One entry of a submission's grade trail: an override, or a regrade with the grade it replaced."""

    kind: Literal["override", "regrade"]
    old_points: float | None = Field(description="The points before (after any earlier override).")
    new_points: float | None = Field(description="The points after; a regrade's is null until it is graded.")
    reason: str
    by: str | None
    at: Utc


class SubmissionPublic(BaseModel):
    """A submission and its grade, as far as the sheet's feedback rule shows it now."""

    id: str
    lab: str
    task: str
    student: str
    attempt: int | None = Field(description="Which of the student's attempts at the task it spent (1, 2, …); "
                                "null: it spent none (a format error, or the grader's own failure).")
    status: SubmissionStatus
    created_at: Utc
    graded_at: Utc | None
    score: float | None = Field(None, description="0–1 (after any override).")
    points: float | None = None
    max_points: float | None = None
    checks: list[CheckPublic] | None = None
    plots: list[dict[str, Any]] | None = None
    feedback_after: Utc | None = Field(None, description="The grade is shown after this (the deadline).")
    error: dict[str, Any] | None = Field(None, description="Why it was not graded: code submission_format "
                                         "(the answer's fault, no attempt spent) or grader (ours).")
    override: OverridePublic | None = None
    answer: SentPublic | None = Field(None, description="What was sent (its student and the course's "
                                      "instructors only).")
    trail: list[GradeChangePublic] | None = Field(None, description="Instructors: every override and regrade of "
                                                  "it, oldest first (the audit trail, never edited).")
    provenance: dict[str, Any] | None = None
    output: str | None = Field(None, description="Code tasks: what your controller printed (capped).")
    fault: dict[str, Any] | None = Field(None, description="Code tasks: why your controller stopped (kind, "
                                         "message, line, traceback of your own code), if it did.")


class SubmissionsPublic(BaseModel):
    data: list[SubmissionPublic]
    count: int


class OverrideRequest(StrictModel):
    points: float = Field(ge=0, examples=[8.5])
    reason: str = Field(min_length=3, max_length=2000, examples=["Misread units; the method was right."])


class RegradeRequest(StrictModel):
    reason: str = Field("", max_length=2000, description="Kept in the grade trail (empty: the sheet's version).",
                        examples=["The settling limit was too strict; fixed in version 2."])


class RegradePublic(BaseModel):
    queued: int


class GradebookTask(BaseModel):
    lab: str
    task: str
    max_points: float


class GradebookRow(BaseModel):
    student: str
    points: dict[str, float | None] = Field(description="'lab/task' → best points (after overrides), null: none.")
    total: float
    overridden: list[str] = Field(default_factory=list, description="The 'lab/task' keys whose points are an "
                                  "instructor's override.")


class VariantExport(BaseModel):
    student: str
    variant: dict[str, Any] = Field(description="The student's drawn values of the randomised settings (flat paths).")
    noise_seed: int = Field(description="The base of their graded runs' noise.")
    specs: dict[str, dict[str, float]] = Field(default_factory=dict, description="Each task's specs as the student "
                                               "drew them (task → name → value).")


class VariantsPublic(BaseModel):
    """Every student's variant of a lab in a course; each item is a file `dynolab lab grade --variant` reads."""

    course: str
    lab: str
    data: list[VariantExport]


class GradebookPublic(BaseModel):
    course: str
    tasks: list[GradebookTask]
    rows: list[GradebookRow]
