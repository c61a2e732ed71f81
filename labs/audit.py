"""How much a task's grade can be trusted: guessing, copying and fairness, measured on drawn variants.

For every task of a sheet, on N made-up students' variants (drawn as :func:`labs.variant_setup` draws
them), the audit gives four shares, each a :class:`Figure`:

- **guess** — a blind guesser's chance of full marks within the attempts allowed. Answer tasks: computed
  from the truths (:mod:`labs.audit_cover`: the best values to try, per check when each verdict is told,
  jointly when it is not) and confirmed by as many simulated guessers on *other* students, who play that
  strategy through :func:`labs.grade` and read only what :func:`labs.visible` shows them. Setup and code
  tasks: the bench's defaults and textbook gains (:func:`labs.audit_runs.blind_answers`), graded. A
  recording task: a window of the student's own bench left idle.
- **copy** — the chance a classmate's correct answer gets full marks: student i's reference answer (its
  recording too) graded on student i+1's variant; without a reference, the answer that is exactly right
  on i's variant (each field's accepted interval's centre).
- **reference** — the share of variants on which the instructor's reference answer gets full marks.
- **honest** — the share on which a simulated honest student does: the lab's ``honest.py`` hook,
  ``honest(task_id, bench, rng) -> (answer, recording | None)``, measuring on a run of their own bench.

A figure the audit cannot compute says so (``rate`` None and a ``note``), never a number it did not
measure. Thresholds are the sheet's (:class:`labs.sheet.AuditThresholds`), a task's own overriding.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from functools import cache
from itertools import combinations
from typing import Any, Protocol

import numpy as np

from sim.settings import Values

from . import audit_cover as C
from . import audit_runs as R
from . import metrics as MX
from .errors import SubmissionFormatError
from .grading import grade, visible
from .sheet import AuditThresholds, LabSheet, Task
from .submissions import Recording
from .variants import task_specs, variant_setup

#: Unlimited attempts, counted as this many: a class's patience, and enough to sweep any built-in range.
UNLIMITED_ATTEMPTS = 50


@dataclass(frozen=True)
class Figure:
    """One share (0–1) measured on ``n`` trials; ``rate`` None when it could not be computed (``note`` says why)."""

    rate: float | None
    n: int = 0
    note: str = ""
    #: Guessing only: the share of simulated guessers who got full marks, and how many played.
    simulated: float | None = None
    simulated_n: int = 0

    def text(self) -> str:
        if self.rate is None:
            return "—"
        s = f"{self.rate * 100:.0f} %"
        return s + (f" (sim {self.simulated * 100:.0f} %)" if self.simulated is not None else "")


@dataclass(frozen=True)
class TaskAudit:
    task: str
    kind: str
    feedback: str
    attempts: int | None
    guess: Figure
    copy: Figure
    reference: Figure
    honest: Figure
    thresholds: AuditThresholds

    def past(self) -> list[str]:
        """The figures past their thresholds, by name (guess, copy: too high; reference, honest: too low)."""
        t = self.thresholds
        limits = {"guess": (self.guess.rate, t.guess_max, 1), "copy": (self.copy.rate, t.copy_max, 1),
                  "reference": (self.reference.rate, t.reference_min, -1),
                  "honest": (self.honest.rate, t.honest_min, -1)}
        return [name for name, (rate, limit, sign) in limits.items() if rate is not None and sign * (rate - limit) > 0]

    def warnings(self) -> list[str]:
        """What is past the thresholds, one sentence each with the numbers."""
        t = self.thresholds
        said = {"guess": f"a blind guesser passes {self.guess.rate or 0:.0%} (at most {t.guess_max:.0%} allowed)",
                "copy": f"a classmate's correct answer passes {self.copy.rate or 0:.0%} "
                        f"(at most {t.copy_max:.0%} allowed)",
                "reference": f"the reference gets full marks on {self.reference.rate or 0:.0%} of variants "
                             f"(at least {t.reference_min:.0%} asked)",
                "honest": f"an honest student gets full marks on {self.honest.rate or 0:.0%} of variants "
                          f"(at least {t.honest_min:.0%} asked)"}
        return [said[name] for name in self.past()]

    def to_json(self) -> dict[str, Any]:
        return {**asdict(self), "warnings": self.warnings()}


@dataclass(frozen=True)
class SheetAudit:
    lab: str
    sha256: str
    variants: int
    run_variants: int
    tasks: tuple[TaskAudit, ...]

    def to_json(self) -> dict[str, Any]:
        return {"lab": self.lab, "sheet_sha256": self.sha256, "variants": self.variants,
                "run_variants": self.run_variants, "tasks": [t.to_json() for t in self.tasks]}

    def warnings(self) -> list[str]:
        return [f"{self.lab}/{t.task}: {w}" for t in self.tasks for w in t.warnings()]


def thresholds(sheet: LabSheet, task: Task) -> AuditThresholds:
    return sheet.audit_of(task)


class Honest(Protocol):
    """``labs/builtin/<lab>/honest.py``'s ``honest``: what an honest student submits for ``task_id`` after
    measuring on a run of their ``bench`` (``labs.variant_setup(sheet, student)``) with noise from ``rng``
    — the answer (as ``labs.grade`` takes it) and the recording it windows, if any. Raises KeyError for a
    task it has no model of (the audit then says "no honest model for this task")."""

    def __call__(self, task_id: str, bench: Values, rng: np.random.Generator) -> tuple[Any, Recording | None]: ...


@dataclass(frozen=True)
class Solutions:
    """The lab's reference and honest-student hooks (built-in labs only; None for an uploaded sheet)."""

    answer: Callable[[str, str], Any] | None = None
    recording: Callable[[str, str], Recording | None] | None = None
    honest: Honest | None = None


def solutions_of(sheet: LabSheet) -> Solutions:
    """The hooks of ``labs/builtin/<id>/`` if ``sheet`` is that built-in sheet's very text (an edited copy
    is another sheet: its reference may no longer hold, and the audit must not assume it does)."""
    from .builtin import LABS, builtin_sheet

    if sheet.id not in LABS or sheet.sha256 != builtin_sheet(sheet.id).sha256:
        return Solutions()

    def hook(module: str, name: str) -> Any:
        try:
            return getattr(importlib.import_module(f"labs.builtin.{sheet.id}.{module}"), name, None)
        except ModuleNotFoundError:
            return None
    return Solutions(hook("reference", "answer"), hook("reference", "recording"), hook("honest", "honest"))


def cached(sol: Solutions) -> Solutions:
    """``sol`` computing each student's reference answer once: the copy, the reference and the pool share it."""
    return Solutions(cache(sol.answer) if sol.answer else None, cache(sol.recording) if sol.recording else None,
                     sol.honest)


def students(prefix: str, n: int, seed: int) -> list[str]:
    """``n`` made-up student names; another ``prefix`` or ``seed`` draws other variants."""
    return [f"{prefix}-{seed}-{i:04d}" for i in range(n)]


def _full(sheet: LabSheet, task: Task, student: str, answer: Any, recording: Recording | None = None) -> bool:
    """Whether the submission gets full marks; a malformed one (a format error) does not."""
    try:
        return grade(sheet, task.id, student, answer, recording).score >= 1.0 - 1e-12
    except SubmissionFormatError:
        return False


def _share(hits: Sequence[bool] | np.ndarray, note: str = "") -> Figure:
    hits = np.asarray(hits, dtype=bool)
    return Figure(float(hits.mean()) if len(hits) else None, len(hits), note)


def audit_sheet(sheet: LabSheet, variants: int = 100, run_variants: int | None = None, seed: int = 0,
                tasks: Sequence[str] | None = None) -> SheetAudit:
    """The audit of every task (or of ``tasks``) on ``variants`` students; setup and code tasks, which run the
    rig, on ``run_variants`` of them (default: at most 20)."""
    sol = cached(solutions_of(sheet))
    n_runs = min(variants, 20) if run_variants is None else run_variants
    out = []
    for task in sheet.tasks:
        if tasks is not None and task.id not in tasks:
            continue
        n = variants if task.kind in ("answer", "recording") else n_runs
        out.append(audit_task(sheet, task, sol, n, seed))
    return SheetAudit(sheet.id, sheet.sha256, variants, n_runs, tuple(out))


def audit_task(sheet: LabSheet, task: Task, sol: Solutions, n: int, seed: int = 0) -> TaskAudit:
    if n < 2:
        why = "it runs the rig for every variant; ask for 2 or more run variants" if n == 0 else \
            "a copy needs two students"
        skipped = Figure(None, 0, f"not audited: {why}")
        return TaskAudit(task.id, task.kind, task.feedback, task.attempts, skipped, skipped, skipped, skipped,
                         thresholds(sheet, task))
    group = students("audit", n, seed)
    if task.kind == "answer":
        guess, copy = _answer_guess(sheet, task, sol, group, seed), _answer_copy(sheet, task, sol, group)
    elif task.kind == "recording":
        guess, copy = _recording_guess(sheet, task, group), _recording_copy(sheet, task, sol, group)
    else:
        guess, copy = _run_guess(sheet, task, group, seed), _run_copy(sheet, task, sol, group, seed)
    return TaskAudit(task.id, task.kind, task.feedback, task.attempts, guess, copy,
                     _reference(sheet, task, sol, group, seed), _honest(sheet, task, sol, group, seed),
                     thresholds(sheet, task))


def attempts_of(task: Task) -> int:
    return task.attempts if task.attempts is not None else UNLIMITED_ATTEMPTS


def _contexts(sheet: LabSheet, group: Sequence[str], task: Task | None = None) -> list[MX.Context]:
    return [MX.Context(variant_setup(sheet, s), specs=task_specs(sheet, task, s) if task else {}) for s in group]


def _answer_guess(sheet: LabSheet, task: Task, sol: Solutions, group: list[str], seed: int) -> Figure:
    """The best strategy learnt from one set of variants, its pass rate on a second (computed from their
    truths), and on a third by guessers graded through the engine: two independent estimates of one chance."""
    k = attempts_of(task)
    n = len(group)
    plan_on = C.field_intervals(task, _contexts(sheet, students("plan", n, seed), task))
    fields = C.field_intervals(task, _contexts(sheet, group, task))
    told = C.per_check_verdicts_known(task, task.feedback == "immediately")
    limit = f"{task.attempts} attempts" if task.attempts is not None else f"unlimited attempts (as {k})"
    if plan_on is None or fields is None:
        return _guess_from_classmates(sheet, task, sol, group, seed, k, limit)
    if told:
        plan = {f.field: C.best_points(f.lo, f.hi, k) for f in plan_on}
        hit = np.all([C.covered(f.lo, f.hi, plan[f.field]) for f in fields], axis=0)
        how = f"best {k} values per field, each check's verdict told ({limit})"
        play: Callable[[str], bool] = lambda s: _play_per_field(sheet, task, s, fields, plan, k)  # noqa: E731
    else:
        guesses = C.joint_guesses(plan_on, k)
        hit = C.joint_passes(fields, guesses)
        how = f"best {len(guesses)} whole answers, nothing told between them ({limit})"
        play = lambda s: any(_full(sheet, task, s, g) for g in guesses)  # noqa: E731
    sims = [play(s) for s in students("guesser", n, seed)]
    return Figure(float(hit.mean()), n, how, float(np.mean(sims)), len(sims))


def _play_per_field(sheet: LabSheet, task: Task, student: str, fields: Sequence[C.FieldIntervals],
                    plan: dict[str, list[float]], k: int) -> bool:
    """One guesser: try each field's next planned value, keep a field once its checks are seen to pass."""
    index = {f.field: 0 for f in fields}
    kept: set[str] = set()
    checks_of = {f.field: set(f.checks) for f in fields}
    for _ in range(k):
        answer = {f.name: _typed(f.type, _pick(plan.get(f.name, []), index.get(f.name, 0))) for f in task.fields}
        g = grade(sheet, task.id, student, answer)
        if g.score >= 1.0 - 1e-12:
            return True
        passed = _passed_checks(task, visible(g.to_json(), task, past_deadline=False))
        for name, checks in checks_of.items():
            if checks <= passed:
                kept.add(name)
            elif name not in kept:
                index[name] += 1
    return False


def _pick(values: list[float], i: int) -> float:
    return values[min(i, len(values) - 1)] if values else 1.0


def _typed(kind: str, x: float) -> float | int:
    """An integer field takes the nearest whole number: a guess the form would accept."""
    return int(round(x)) if kind == "integer" else x


def _passed_checks(task: Task, shown: dict[str, Any]) -> set[str]:
    """The checks a student can tell passed from what they were shown (verdicts, or a decodable score)."""
    if "checks" in shown:
        by_name: dict[str, bool] = {}
        for c in shown["checks"]:
            by_name[c["name"]] = by_name.get(c["name"], True) and bool(c["passed"])
        return {n for n, ok in by_name.items() if ok}
    for r in range(len(task.checks) + 1):
        for subset in combinations(task.checks, r):
            if math.isclose(sum(c.points for c in subset), shown.get("points", -1.0), abs_tol=1e-9):
                return {c.name for c in subset}
    return set()


def _guess_from_classmates(sheet: LabSheet, task: Task, sol: Solutions, group: list[str], seed: int, k: int,
                           limit: str) -> Figure:
    """Checks the audit cannot invert: the guesser tries classmates' reference answers, the most-passing first."""
    if sol.answer is None:
        return Figure(None, 0, f"checks ({', '.join(c.metric for c in task.checks)}) are not an interval of one "
                               "field, and the sheet has no reference answers to guess from")
    pool = [sol.answer(task.id, s) for s in students("plan", min(len(group), 20), seed)]
    passes = np.array([[_full(sheet, task, s, a) for s in group] for a in pool])
    chosen, left = [], np.ones(len(group), dtype=bool)
    for _ in range(min(k, len(pool))):
        gain = (passes & left).sum(axis=1)
        i = int(np.argmax(gain))
        if gain[i] == 0:
            break
        chosen.append(pool[i])
        left &= ~passes[i]
    sims = [any(_full(sheet, task, s, a) for a in chosen) for s in students("guesser", len(group), seed)]
    return Figure(float((~left).mean()), len(group), f"{len(chosen)} classmates' answers that pass most "
                  f"variants, tried in turn ({limit})", float(np.mean(sims)), len(sims))


def _exact_answer(task: Task, fields: Sequence[C.FieldIntervals] | None, i: int) -> dict[str, float] | None:
    if fields is None:
        return None
    return {f.field: float((f.lo[i] + f.hi[i]) / 2) for f in fields}


def _answer_copy(sheet: LabSheet, task: Task, sol: Solutions, group: list[str]) -> Figure:
    n = len(group)
    if n < 2:
        return Figure(None, 0, "needs two students")
    if sol.answer is not None:
        answers = [sol.answer(task.id, s) for s in group]
        note = "student i's reference answer on student i+1's variant"
    else:
        fields = C.field_intervals(task, _contexts(sheet, group, task))
        if fields is None:
            return Figure(None, 0, "no reference answer and checks the audit cannot invert")
        answers = [_exact_answer(task, fields, i) for i in range(n)]
        note = "the exact answer of student i's variant on student i+1's"
    return _share([_full(sheet, task, group[(i + 1) % n], answers[i]) for i in range(n)], note)


def _reference(sheet: LabSheet, task: Task, sol: Solutions, group: list[str], seed: int) -> Figure:
    if sol.answer is None:
        return Figure(None, 0, "no reference answer (labs/builtin/<lab>/reference.py) for this sheet")
    try:
        answers = [sol.answer(task.id, s) for s in group]
    except KeyError:
        return Figure(None, 0, "the reference has no answer for this task")
    recs = [sol.recording(task.id, s) if sol.recording else None for s in group]
    return _graded(sheet, task, group, answers, recs, seed, "the reference answer on each variant")


def _honest(sheet: LabSheet, task: Task, sol: Solutions, group: list[str], seed: int) -> Figure:
    if sol.honest is None:
        return Figure(None, 0, "no honest model")
    answers, recs = [], []
    for i, s in enumerate(group):
        try:
            # A task with specs hands the student's own (they read them on the task); the others' hooks
            # predate specs and take none.
            specs = {"specs": task_specs(sheet, task, s)} if task.specs else {}
            a, rec = sol.honest(task.id, variant_setup(sheet, s), np.random.default_rng([seed, i]), **specs)
        except KeyError:
            return Figure(None, 0, "no honest model for this task")
        answers.append(a)
        recs.append(rec)
    return _graded(sheet, task, group, answers, recs, seed, "an honest student measuring on their own bench")


def _graded(sheet: LabSheet, task: Task, group: list[str], answers: list[Any], recs: list[Recording | None],
            seed: int, note: str) -> Figure:
    if task.kind in ("setup", "code"):
        return _share(R.scores(sheet, task, list(zip(group, answers, strict=True)), seed) >= 1.0 - 1e-12, note)
    return _share([_full(sheet, task, s, a, r) for s, a, r in zip(group, answers, recs, strict=True)], note)


def _run_guess(sheet: LabSheet, task: Task, group: list[str], seed: int) -> Figure:
    blind = R.blind_answers(task)[: attempts_of(task)]
    pairs = [(s, a) for _, a in blind for s in group]
    full = R.scores(sheet, task, pairs, seed).reshape(len(blind), len(group)) >= 1.0 - 1e-12
    labels = "; ".join(label for label, _ in blind)
    # No strategy to compute beside the guesses themselves: grading each on every variant is the figure.
    return Figure(float(full.any(axis=0).mean()), len(group), f"graded, any of: {labels}")


def _run_copy(sheet: LabSheet, task: Task, sol: Solutions, group: list[str], seed: int) -> Figure:
    if sol.answer is None:
        return Figure(None, 0, "no reference answer to copy")
    answers = [sol.answer(task.id, s) for s in group]
    n = len(group)
    if R.same_answer(answers):
        return _share(R.scores(sheet, task, [(s, answers[0]) for s in group], seed) >= 1.0 - 1e-12,
                      "every student's reference is the same answer: a copy is the reference")
    pairs = [(group[(i + 1) % n], answers[i]) for i in range(n)]
    return _share(R.scores(sheet, task, pairs, seed) >= 1.0 - 1e-12, "student i's reference on student i+1's variant")


def _recording_guess(sheet: LabSheet, task: Task, group: list[str]) -> Figure:
    """A window of the student's own bench doing nothing: all a guesser can submit without the experiment."""
    from sim.rigs import RIGS

    rig = RIGS[sheet.rig]
    length = max(task.min_duration_s, 0.05) * 2
    hits = []
    for s in group:
        bench = variant_setup(sheet, s)
        out = rig.batch([rig.config(bench)], np.random.default_rng(0)).advance(
            int(round(length / rig.sample_period_s(bench))))[0]
        rec = Recording(out, rig.columns, bench)
        hits.append(_full(sheet, task, s, {"window": {"start_s": 0.0, "end_s": length}}, rec))
    return Figure(float(np.mean(hits)), len(group), "graded: a window of their own idle bench")


def _recording_copy(sheet: LabSheet, task: Task, sol: Solutions, group: list[str]) -> Figure:
    if sol.answer is None or sol.recording is None:
        return Figure(None, 0, "no reference recording to copy")
    n, answer, recording = len(group), sol.answer, sol.recording
    return _share([_full(sheet, task, group[(i + 1) % n], answer(task.id, group[i]), recording(task.id, group[i]))
                   for i in range(n)], "student i's reference window, submitted by student i+1")


__all__ = ["Figure", "SheetAudit", "TaskAudit", "audit_sheet", "audit_task", "thresholds"]
