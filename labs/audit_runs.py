"""Grading many (student, setup) pairs of a setup or code task at once, for the audit.

``labs.grade`` runs one submission per batch; the audit grades the same few setups (the reference, the
bench's defaults, textbook gains, a classmate's answer) on tens of variants, so it stacks every pair's
scenarios into the rig's batch engine (:func:`labs.runs.run_scenarios`) and a code task's into one
sandbox exchange (:func:`labs.code_runs.run_code`), then judges each pair's runs exactly as a grade does.
The noise differs from a real grade's (one generator per chunk, not per submission) but has the same law.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

import sandbox
from sim.errors import SettingError
from sim.rigs import RIGS
from sim.settings import Value, Values

from .errors import SubmissionFormatError
from .grading import _grade_runs
from .runs import ScenarioRun, run_scenarios, scenario_setups
from .sheet import LabSheet, Scenario, Task
from .submissions import parse_code, parse_setup
from .variants import task_specs, variant_setup

#: Bytes of traces one chunk may hold ((rows, columns, steps) float64): a 100 s run is 16 MB a row.
CHUNK_BYTES = 256 * 2**20

#: Gains from a first course in control, for a guesser who tunes nothing: P, PI and PID by rule of thumb.
TEXTBOOK_PID: tuple[dict[str, float], ...] = ({"kp": 10.0, "ki": 0.0, "kd": 0.0},
                                               {"kp": 10.0, "ki": 10.0, "kd": 0.0},
                                               {"kp": 10.0, "ki": 10.0, "kd": 0.1})
#: The code a student hands in without writing any: a controller that outputs 0 V.
ZERO_CODE = """class Controller:
    def reset(self, params):
        pass

    def step(self, t, m):
        return 0.0
"""


def blind_answers(task: Task) -> list[tuple[str, Any]]:
    """(label, answer) a guesser tries on a setup or code task without working it."""
    if task.kind == "code":
        return [("a controller that outputs 0 V", {"code": ZERO_CODE})]
    out: list[tuple[str, Any]] = [("the bench's defaults untouched", {"setup": {}})]
    if "controller.pid" in task.allowed:
        for g in TEXTBOOK_PID:
            out.append((f"textbook PID {g['kp']:g}/{g['ki']:g}/{g['kd']:g}", {"setup": {"controller": {"pid": g}}}))
    return out


def _rows_per_chunk(sheet: LabSheet, task: Task, rows: Sequence[Values]) -> int:
    assert task.run is not None
    rig = RIGS[sheet.rig]
    steps = task.run.duration_s / rig.sample_period_s(rows[0]) if rows else 1.0
    per_row = steps * len(rig.columns) * 8 * (2 if task.run.baseline else 1)
    return max(1, int(CHUNK_BYTES // per_row))


def scores(sheet: LabSheet, task: Task, pairs: Sequence[tuple[str, Any]], seed: int = 0) -> np.ndarray:
    """The score (0–1) of each (student, answer) pair; a malformed answer or a faulting controller scores 0."""
    assert task.run is not None
    out = np.zeros(len(pairs))
    jobs: list[tuple[int, list[tuple[Scenario, Values]]]] = []
    specs = [task_specs(sheet, task, student) for student, _ in pairs]
    for i, (student, answer) in enumerate(pairs):
        variant = variant_setup(sheet, student)
        try:
            if task.kind == "code":
                parse_code(task, answer)
                setups = scenario_setups(sheet, task, variant, specs[i])
            else:
                setups = scenario_setups(sheet, task, parse_setup(sheet, task, answer, variant), specs[i])
        except (SubmissionFormatError, SettingError):
            continue
        jobs.append((i, setups))
    by_code: dict[str, list[tuple[int, list[tuple[Scenario, Values]]]]] = {}
    for i, setups in jobs:
        key = pairs[i][1]["code"] if task.kind == "code" else ""
        by_code.setdefault(key, []).append((i, setups))
    for code, group in by_code.items():
        per = max(1, _rows_per_chunk(sheet, task, [v for _, v in group[0][1]]) // len(group[0][1]))
        for start in range(0, len(group), per):
            chunk = group[start:start + per]
            flat = [s for _, setups in chunk for s in setups]
            runs = _run(sheet, task, code, flat, seed + start)
            if runs is None:
                continue
            at = 0
            for i, setups in chunk:
                mine = runs[at:at + len(setups)]
                at += len(setups)
                results = _grade_runs(task, mine, specs[i])
                out[i] = sum(r.points for r in results) / task.points
    return out


def _run(sheet: LabSheet, task: Task, code: str, flat: list[tuple[Scenario, Values]],
         seed: int) -> list[ScenarioRun] | None:
    """Every row stepped together; None when the student's code faults (every pair of it scores 0)."""
    if task.kind != "code":
        return run_scenarios(sheet, task, flat, seed)
    from .code_runs import run_code

    try:
        # Trusted, in this process: the audit runs only the lab's own code (its reference, honest students
        # and blind guesses), never a student's.
        runs, _ = run_code(sheet, task, code, flat, seed, trusted=True)
    except sandbox.ControllerFault:
        return None
    return runs


def same_answer(answers: Sequence[Any]) -> bool:
    """Whether every student's answer is one and the same (then a copy is the reference itself)."""
    first = repr(answers[0]) if answers else ""
    return all(repr(a) == first for a in answers)


def bench_changes(values: Values, sheet: LabSheet) -> dict[str, Value]:
    """The randomised values of a bench: what a copied recording would have to share."""
    return {r.path: values[r.path] for r in sheet.randomise}
