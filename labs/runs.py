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

from sim.rigs import RIGS
from sim.settings.spec import Value, Values
from sim.trace import Trace

from .errors import GraderError
from .sheet import LabSheet, Scenario, Task


@dataclass(frozen=True)
class ScenarioRun:
    scenario: Scenario
    setup: Values
    trace: Trace
    baseline: Trace | None


def scenario_setups(sheet: LabSheet, task: Task, student_setup: Mapping[str, Value]) -> list[tuple[Scenario, Values]]:
    """The validated setup of every scenario; a SettingError names the student's path at fault."""
    assert task.run is not None
    rig = RIGS[sheet.rig]
    out = []
    for sc in task.run.scenarios:
        values = rig.settings.validate({**dict(task.run.base), **dict(sc.changes)}, base=student_setup)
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
    out = batch.advance(n_steps)
    units = dict(rig.units)
    # One transposing copy for the whole batch, then every column a contiguous view of it: a column-by-column
    # copy of the strided rows was a third of a PID grade's time.
    by_column = np.ascontiguousarray(out.transpose(0, 2, 1))
    traces = [Trace({name: by_column[i, j] for j, name in enumerate(rig.columns)}, units) for i in range(len(rows))]
    n = len(setups)
    return [ScenarioRun(sc, values, traces[i], traces[n + i] if task.run.baseline else None)
            for i, (sc, values) in enumerate(setups)]
