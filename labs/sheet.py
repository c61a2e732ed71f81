"""A lab sheet as the grader uses it: what the lab fixes, varies and grades, as frozen dataclasses.

The front matter's format is declared in :mod:`labs.schema` and read by
:mod:`labs.reader` (every issue at its file, line and field); this module
holds only the values read, and what follows from them that several parts
need alike — which settings the lab sets, and so which a student may set.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from datetime import datetime
from typing import Any, Literal

from sim.rigs import RIGS
from sim.settings import Value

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
class Spec:
    """One number of a task's specification, drawn per student and shown to them: *their* target.

    A plant parameter is the student's to measure and stays hidden; a spec is what they are asked to meet
    (an overshoot, a time constant, a disturbance's period), so it is printed on their task. Drawing it per
    student is what makes a classmate's answer, tuned to another spec, fail. ``setting``: a setting of the
    rig the value also sets in every run of the task (the reference's period the student must learn).
    """

    name: str
    low: float = 0.0
    high: float = 0.0
    choices: tuple[float, ...] = ()
    unit: str = ""
    label: str = ""
    setting: str = ""
    #: Significant digits the drawn value keeps: a spec reads like one on a datasheet (0.183 s).
    digits: int = 3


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
    #: The task's spec whose drawn value is this check's limit or target (``at_most: {spec: NAME}``); the
    #: comparison's own field then holds NaN, a placeholder never compared with.
    spec: str | None = None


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
    """What ``dynolab lab audit`` holds a task to, each a fraction in [0, 1]."""

    #: The most a blind guesser's chance to pass within the attempts allowed may be.
    guess_max: float = 0.05
    #: The most the chance that another student's correct answer passes may be.
    copy_max: float = 0.05
    #: The least share of variants on which the reference answer gets full marks.
    reference_min: float = 1.0
    #: The least share of variants on which a simulated honest student gets full marks.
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
    #: This task's own audit thresholds; None: the sheet's (:meth:`LabSheet.audit_of`).
    audit: AuditThresholds | None = None
    #: The numbers of its specification each student draws and reads (:class:`Spec`).
    specs: tuple[Spec, ...] = ()

    def spec_settings(self, drawn: Mapping[str, Value]) -> dict[str, Value]:
        """The settings the drawn specs set in every run (``drawn``: this task's ``{name: value}``)."""
        return {s.setting: drawn[s.name] for s in self.specs if s.setting}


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

    def audit_of(self, task: Task) -> AuditThresholds:
        return task.audit or self.audit

    def hidden_paths(self) -> frozenset[str]:
        """The student's own parameters, the paths the sheet randomises: what of them a student is shown is
        decided by :func:`labs.feedback.hidden_paths`."""
        return frozenset(r.path for r in self.randomise)

    def locked_paths(self) -> frozenset[str]:
        """What a student may never set in this lab, in a session or a submission: what it fixes and randomises."""
        return frozenset(self.fixed) | self.hidden_paths()

    def task_locked_paths(self, task: Task) -> frozenset[str]:
        """What a setup or code task's runs set besides: the lab's locks, the run's base, every scenario's changes."""
        run = task.run
        if run is None:
            return self.locked_paths()
        return (self.locked_paths() | {p for p, _ in run.base} | {p for s in run.scenarios for p, _ in s.changes}
                | {s.setting for s in task.specs if s.setting})

    def settable_paths(self, task: Task) -> tuple[str, ...]:
        """The settings a setup task lets its student set: those under its ``allowed`` prefixes that the lab
        does not set. The submission's JSON Schema offers exactly these and the parser accepts exactly these."""
        locked = self.task_locked_paths(task)
        return tuple(s.path for s in RIGS[self.rig].settings
                     if s.path not in locked and any(allows(a, s.path) for a in task.allowed))


def allows(prefix: str, path: str) -> bool:
    """``prefix`` (``controller.pid``) names ``path`` (``controller.pid.kp``) or is it."""
    return path == prefix or path.startswith(prefix + ".")
