"""Grading one setup task on many students' variants at once: every student's scenarios in one sim batch.

``labs.grade`` runs one student's scenarios as one batch; a claim about *every* variant ("the reference
meets the spec on 400 drawn motors") would take minutes that way. Here every student's every scenario is a
row of one batch (HOUSE.md: vectorise over sessions), judged by the grader's own checks. The noise differs
from a real grade's (one generator for the whole batch), which is what a claim over variants wants anyway.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

import labs
from labs import grading as GR
from labs.runs import ScenarioRun, _columns_of, scenario_setups
from labs.submissions import parse_setup
from labs.variants import task_specs
from sim.rigs import RIGS
from sim.trace import Trace


def students(n: int, prefix: str = "student") -> list[str]:
    return [f"{prefix}-{i}" for i in range(n)]


def grade_setup_many(lab: str, task_id: str, names: list[str], answer: Callable[[str], Any],
                     seed: int = 0) -> dict[str, list[GR.CheckResult]]:
    """``{student: check results}`` of ``answer(student)`` on each student's variant, one batch for all."""
    sheet = labs.builtin_sheet(lab)
    task = sheet.task(task_id)
    assert task.run is not None and task.kind == "setup"
    rig = RIGS[sheet.rig]
    per: list[tuple[str, list[tuple[Any, Any]]]] = []
    rows = []
    for name in names:
        variant = labs.variant_setup(sheet, name)
        setups = scenario_setups(sheet, task, parse_setup(sheet, task, answer(name), variant),
                                 task_specs(sheet, task, name))
        per.append((name, setups))
        rows += [v for _, v in setups]
        if task.run.baseline:
            rows += [rig.settings.validate(dict(task.run.baseline), base=v) for _, v in setups]
    n_steps = int(round(task.run.duration_s / rig.sample_period_s(rows[0])))
    batch = rig.batch([rig.config(v) for v in rows], np.random.default_rng(seed))
    by_column = _columns_of(batch, len(rows), len(rig.columns), n_steps)
    units = dict(rig.units)
    traces = [Trace({c: by_column[i, j] for j, c in enumerate(rig.columns)}, units) for i in range(len(rows))]
    out, i = {}, 0
    for name, setups in per:
        n = len(setups)
        mine = traces[i:i + n]
        base = traces[i + n:i + 2 * n] if task.run.baseline else [None] * n
        i += 2 * n if task.run.baseline else n
        runs = [ScenarioRun(sc, v, mine[k], base[k]) for k, (sc, v) in enumerate(setups)]
        out[name] = GR._grade_runs(task, runs, task_specs(sheet, task, name))
    return out


def full_marks(results: dict[str, list[GR.CheckResult]]) -> float:
    """The share of students whose every check passed."""
    return float(np.mean([all(c.passed for c in r) for r in results.values()]))
