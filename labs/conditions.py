"""The conditions of a task's run that a student may put on their own lab bench.

A setup task grades the student's settings in scenarios the sheet declares
(a 2 rad/s step at 0.2 s, a brake step at 3 s); the bench they tune on
should run the one they are shown, not the rig's defaults. Only what the
student can see goes out: the run's base, the specs drawn for them (which
their task already shows) and the first visible scenario's changes, never
a hidden scenario's and never a path the lab locks (its fixes and the
student's own drawn parameters, which the bench already runs).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from sim.settings import Value

from .sheet import LabSheet, Task


@dataclass(frozen=True)
class BenchConditions:
    #: The visible scenario's name, as the grade's plot is captioned ("the 2 rad/s step").
    scenario: str
    duration_s: float
    #: Flat paths → values: what the grader's run sets there besides the student's own settings.
    setup: Mapping[str, Value]


def bench_conditions(sheet: LabSheet, task: Task, specs: Mapping[str, float] | None) -> BenchConditions | None:
    """The run a student sees for ``task``, on their bench; None if it has no run or shows none of its scenarios.

    ``specs``: the task's specs as the student drew them; None (an instructor) leaves out the settings they set.
    """
    run = task.run
    visible = next((s for s in run.scenarios if not s.hidden), None) if run is not None else None
    if run is None or visible is None:
        return None
    drawn = task.spec_settings(specs) if specs is not None and all(s.name in specs for s in task.specs) else {}
    locked = sheet.locked_paths()
    setup = {p: v for p, v in {**dict(run.base), **drawn, **dict(visible.changes)}.items() if p not in locked}
    return BenchConditions(scenario=visible.name, duration_s=run.duration_s, setup=setup)
