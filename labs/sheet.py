"""A lab sheet: YAML front matter (what the lab fixes, varies and grades) + Markdown.

:func:`load_sheet` reads one file and either returns a :class:`LabSheet` or
raises :class:`~labs.errors.SheetError` listing *every* problem with its
file, line and field — an instructor fixes a sheet in one pass, not one
error per upload. Every setting a sheet names is a declared setting of its
rig (:mod:`sim.rigs`), checked by that setting's own rule; the schema
itself is checked in :mod:`labs.schema`.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any, Literal

import yaml

from sim.settings.spec import Value

from . import yamlmarks
from .errors import SheetError, SheetIssue

TaskKind = Literal["answer", "setup", "recording", "code"]
Feedback = Literal["immediately", "score_only", "after_deadline"]
FEEDBACK: tuple[str, ...] = ("immediately", "score_only", "after_deadline")


@dataclass(frozen=True)
class Randomise:
    """How one physical parameter varies between students: a range, ± a fraction of its base, or a list."""

    path: str
    kind: Literal["range", "relative", "choices"]
    low: float = 0.0
    high: float = 0.0
    choices: tuple[Value, ...] = ()


@dataclass(frozen=True)
class AnswerField:
    name: str
    type: Literal["number", "integer", "choice"]
    unit: str = ""
    label: str = ""
    choices: tuple[str, ...] = ()


@dataclass(frozen=True)
class Check:
    """One graded comparison: ``metric(args)`` against a limit, a band or a target ± tolerance."""

    name: str
    metric: str
    points: float
    args: tuple[tuple[str, Any], ...] = ()
    at_most: float | None = None
    at_least: float | None = None
    band: tuple[float, float] | None = None
    target: float | None = None
    truth: str | None = None
    tolerance: float | None = None
    relative: bool = False
    unit: str = ""
    label: str = ""
    feedback: str = ""
    #: Scenario names the check applies to; empty: all of them.
    scenarios: tuple[str, ...] = ()


@dataclass(frozen=True)
class Scenario:
    """One run of a submitted setup: visible ones the student can reproduce, hidden ones they never saw."""

    name: str
    changes: tuple[tuple[str, Value], ...] = ()
    seed: int = 0
    hidden: bool = False


@dataclass(frozen=True)
class RunSpec:
    duration_s: float
    base: tuple[tuple[str, Value], ...]
    scenarios: tuple[Scenario, ...]
    #: Changes that turn the student's setup into the comparison run (AFC off), or empty.
    baseline: tuple[tuple[str, Value], ...] = ()
    plot_signal: str = ""
    plot_from_s: float = 0.0


@dataclass(frozen=True)
class AuditThresholds:
    """What :mod:`labs.audit` holds a task to: at most this chance to pass by guessing or by copying a
    classmate's correct answer, at least this share of variants on which the reference and an honest
    student get full marks (``dynolab lab validate`` warns past them)."""

    guess_max: float = 0.05
    copy_max: float = 0.05
    reference_min: float = 1.0
    honest_min: float = 0.99


@dataclass(frozen=True)
class Task:
    id: str
    title: str
    points: float
    kind: TaskKind
    checks: tuple[Check, ...]
    fields: tuple[AnswerField, ...] = ()
    #: Setup tasks: the setting prefixes the student may set (``controller.pid``).
    allowed: tuple[str, ...] = ()
    #: Code tasks: the settings each scenario's ``reset(params)`` receives, besides the period and the limits.
    params: tuple[str, ...] = ()
    run: RunSpec | None = None
    #: Recording tasks: columns the window must have, and its shortest length.
    columns: tuple[str, ...] = ()
    min_duration_s: float = 0.0
    attempts: int | None = None
    cooldown_s: float = 0.0
    deadline: datetime | None = None
    feedback: Feedback = "immediately"
    #: The audit's thresholds for this task; None: the sheet's.
    audit: AuditThresholds | None = None


@dataclass(frozen=True)
class LabSheet:
    id: str
    title: str
    version: str
    rig: str
    seed: int
    fixes: tuple[tuple[str, Value], ...]
    randomise: tuple[Randomise, ...]
    tasks: tuple[Task, ...]
    body: str
    file: str
    sha256: str
    audit: AuditThresholds = AuditThresholds()

    def task(self, task_id: str) -> Task:
        for t in self.tasks:
            if t.id == task_id:
                return t
        raise KeyError(task_id)

    @property
    def fixed(self) -> dict[str, Value]:
        return dict(self.fixes)


def split_front_matter(text: str) -> tuple[str, str, int]:
    """(YAML text, Markdown body, line offset of the YAML); raises ValueError without front matter."""
    lines = text.splitlines(keepends=True)
    if not lines or lines[0].strip() != "---":
        raise ValueError("a lab sheet starts with a line '---' and YAML front matter")
    for i in range(1, len(lines)):
        if lines[i].strip() == "---":
            return "".join(lines[1:i]), "".join(lines[i + 1:]), 1
    raise ValueError("the front matter has no closing '---' line")


def parse_sheet(text: str, file: str = "<sheet>") -> LabSheet:
    """The sheet in ``text`` (named ``file`` in its errors); :class:`SheetError` with every issue."""
    from .schema import Reader

    try:
        front, body, offset = split_front_matter(text)
    except ValueError as exc:
        raise SheetError([SheetIssue(file, 1, "front matter", str(exc))]) from None
    try:
        doc = yamlmarks.load(front, offset)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 + offset if mark is not None else 1
        problem = getattr(exc, "problem", None) or str(exc)
        raise SheetError([SheetIssue(file, line, "front matter", f"not valid YAML: {problem}")]) from None
    reader = Reader(doc, file)
    sheet = reader.sheet(body, hashlib.sha256(text.encode()).hexdigest())
    if reader.issues or sheet is None:
        raise SheetError(reader.issues)
    return sheet


def load_sheet(path: str | Path) -> LabSheet:
    """The sheet at ``path``; :class:`SheetError` (file, line, field each) if anything is wrong."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SheetError([SheetIssue(str(p), 1, "file", f"cannot read: {exc}")]) from None
    return parse_sheet(text, str(p))


def validate_sheet(path: str | Path) -> list[SheetIssue]:
    """Every issue of the sheet at ``path`` (empty if it is good)."""
    try:
        load_sheet(path)
    except SheetError as exc:
        return exc.issues
    return []
