"""Re-running a submitted setup on the student's variant, every scenario in one batch.

The grader never trusts a student's own run: it builds each scenario's
setup (the variant, the sheet's fixes, the run's base, the student's
settings, the scenario's changes), checks it with the rig's declarations
and steps all of them — and their baselines — through one sim batch, so a
task with four scenarios costs about one run of Python overhead.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from sim.batch import RigBatch
from sim.rigs import RIGS
from sim.settings import Value, Values
from sim.trace import Trace

from .errors import GraderError
from .sheet import LabSheet, Scenario, Task


@dataclass(frozen=True)
class ScenarioRun:
    scenario: Scenario
    setup: Values
    trace: Trace
    baseline: Trace | None


def scenario_setups(sheet: LabSheet, task: Task, student_setup: Mapping[str, Value],
                    specs: Mapping[str, float] | None = None) -> list[tuple[Scenario, Values]]:
    """The validated setup of every scenario; a SettingError names the student's path at fault.

    ``specs``: the task's specs as the student drew them; those that set a setting set it over the run's
    base (a scenario's changes still win). A task whose specs set settings cannot run without them.
    """
    assert task.run is not None
    if specs is None and any(s.setting for s in task.specs):
        raise GraderError(f"{sheet.id}/{task.id}: its runs need the student's specs")
    rig = RIGS[sheet.rig]
    drawn = task.spec_settings(specs) if specs is not None else {}
    out = []
    for sc in task.run.scenarios:
        values = rig.settings.validate({**dict(task.run.base), **drawn, **dict(sc.changes)}, base=student_setup)
        out.append((sc, values))
    return out


def run_scenarios(sheet: LabSheet, task: Task, setups: list[tuple[Scenario, Values]],
                  noise_seed: int) -> list[ScenarioRun]:
    """Every scenario (and its baseline, if the task has one) stepped together."""
    assert task.run is not None
    rig = RIGS[sheet.rig]
    rows: list[Values] = []
    for _, values in setups:
        rows.append(values)
    if task.run.baseline:
        rows += [rig.settings.validate(dict(task.run.baseline), base=v) for _, v in setups]
    configs = [rig.config(v) for v in rows]
    periods = {rig.sample_period_s(v) for v in rows}
    if len(periods) != 1:
        raise GraderError(f"{sheet.id}/{task.id}: scenarios must share one control period")
    dt = periods.pop()
    n_steps = int(round(task.run.duration_s / dt))
    # One generator per submission, seeded from the student and every scenario's seed: reproducible.
    rng = np.random.default_rng([noise_seed, *(sc.seed for sc, _ in setups)])
    batch = rig.batch(configs, rng)
    by_column = _columns_of(batch, len(rows), len(rig.columns), n_steps)
    units = dict(rig.units)
    traces = [Trace({name: by_column[i, j] for j, name in enumerate(rig.columns)}, units) for i in range(len(rows))]
    n = len(setups)
    return [ScenarioRun(sc, values, traces[i], traces[n + i] if task.run.baseline else None)
            for i, (sc, values) in enumerate(setups)]


#: Steps per kernel call while grading: a chunk of every row (1024 × 20 columns × 8 B a row) stays in cache
#: while it is turned into columns.
CHUNK_STEPS = 1024


def _columns_of(batch: RigBatch, n_rows: int, n_columns: int, n_steps: int) -> np.ndarray:
    """``(rows, columns, steps)``: every column of every row contiguous, for the metrics.

    The batch writes steps as rows of columns; turning a whole run around at the end (``ascontiguousarray``
    of the transposed output) was a third of an AFC grade — twice the memory, none of it in cache. Stepping
    in chunks draws the same noise as one call (sim's batch contract), so the trace is the same.
    """
    by_column = np.empty((n_rows, n_columns, n_steps))
    buffer = np.empty((n_rows, CHUNK_STEPS, n_columns))
    for start in range(0, n_steps, CHUNK_STEPS):
        m = min(CHUNK_STEPS, n_steps - start)
        chunk = batch.advance(m, out=buffer[:, :m]) if m == CHUNK_STEPS else batch.advance(m)
        by_column[:, :, start:start + m] = chunk.transpose(0, 2, 1)
    return by_column
