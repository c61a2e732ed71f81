"""How long a student's code may take: a few times what the task's reference controller costs, not half a minute.

A ``step()`` that sleeps spends no CPU, so the CPU limit never stops it; only
the wall clock did, at twice the CPU budget plus the start allowance (32 s on
pid_tuning's speed_code), and the grading worker was the student's for all
that time (issue 20: three such submissions held another student's grade
97 s). So each task's budgets follow from a measured run of a reference
controller on the same scenarios, in the same sandbox:

- the code's own time answering ``step()`` (the machine's waits for a CPU
  left out): :data:`ANSWER_PER_REFERENCE` times the reference's, at least
  :data:`ANSWER_FLOOR_S`;
- the whole run's wall clock: :data:`WALL_PER_REFERENCE` times the
  reference's, at least :data:`WALL_FLOOR_S`, never more than before.

The reference is a proportional law in plain Python: an honest student's
controller costs about as much per step (the grader's plant, not the code,
is most of a run). It is measured on :data:`PROBE_STEPS` periods and scaled
to the run, once per task, scenario count and process.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import sandbox
from sim.rigs import RIGS
from sim.settings import Values

from .code_runs import _plant, limits_for, step_code
from .errors import GraderError
from .sheet import LabSheet, Scenario, Task

#: The stand-in reference: a P law with the output clipped, what the cheapest honest controller does per step.
REFERENCE_CODE = '''
class Controller:
    def reset(self, params):
        self.u_min, self.u_max = params["u_min_v"], params["u_max_v"]

    def step(self, t, m):
        return min(max(0.5 * (m.reference - m.velocity_rad_s), self.u_min), self.u_max)
'''
#: Periods the reference is timed on: enough to average the per-step cost, few enough to cost well under a second.
PROBE_STEPS = 1000
#: A student's ``step()`` may take 8× the reference's time: most of the reference's is the exchange itself, so
#: a PID with a filter or two fits many times over; a ``step()`` that sleeps 50 ms is stopped in about 2 s ...
ANSWER_PER_REFERENCE = 8.0
#: ... and at least this long in all (a short run's budget is then not one scheduler hiccup).
ANSWER_FLOOR_S = 1.0
#: The whole run may take 3× the reference's wall clock (the plant's time varies with the machine's load) ...
WALL_PER_REFERENCE = 3.0
#: ... and at least this long.
WALL_FLOOR_S = 5.0
#: A code task's cooldown when its sheet gives none: even budgeted, one student queueing all their attempts at
#: once would hold the grading worker the class shares for a while.
CODE_COOLDOWN_S = 30.0


@dataclass(frozen=True)
class ReferenceCost:
    """What the reference took on a task's scenarios, scaled to the whole run (s)."""

    wall_s: float
    answer_s: float


_measured: dict[tuple[str, str, int], ReferenceCost] = {}


def reference_cost(sheet: LabSheet, task: Task, setups: list[tuple[Scenario, Values]],
                   noise_seed: int) -> ReferenceCost:
    """The reference's cost on these scenarios (measured once per sheet, task and scenario count)."""
    key = (sheet.sha256, task.id, len(setups))
    if key not in _measured:
        _measured[key] = _measure(sheet, task, setups, noise_seed)
    return _measured[key]


def _measure(sheet: LabSheet, task: Task, setups: list[tuple[Scenario, Values]], noise_seed: int) -> ReferenceCost:
    plant = _plant(sheet, task, setups, noise_seed)
    n = min(plant.n_steps, PROBE_STEPS)
    began = time.monotonic()
    try:
        with sandbox.SandboxedController(REFERENCE_CODE, plant.params, (-plant.dac_v, plant.dac_v),
                                         limits_for(n, len(setups))) as reference:
            ready = time.monotonic()
            step_code(reference, plant.stepper, n)
            answer_s = reference.code_s()
    except sandbox.ControllerFault as fault:  # ours, not the student's: their code has not run yet
        raise GraderError(f"{sheet.id}/{task.id}: the reference controller failed: {fault.message}") from fault
    stepping_s = time.monotonic() - ready
    scale = plant.n_steps / n
    return ReferenceCost(wall_s=(ready - began) + stepping_s * scale, answer_s=answer_s * scale)


def code_limits(sheet: LabSheet, task: Task, setups: list[tuple[Scenario, Values]],
                noise_seed: int) -> sandbox.Limits:
    """The sandbox's limits for a student's code on ``setups``: the CPU budget as ever, the time budgets
    from the reference's cost."""
    assert task.run is not None and setups
    n_steps = int(round(task.run.duration_s / RIGS[sheet.rig].sample_period_s(setups[0][1])))
    base = limits_for(n_steps, len(setups))
    cost = reference_cost(sheet, task, setups, noise_seed)
    wall_s = min(base.wall_limit_s, max(WALL_FLOOR_S, WALL_PER_REFERENCE * cost.wall_s))
    return sandbox.Limits(cpu_s=base.cpu_s, wall_s=wall_s,
                          answer_s=max(ANSWER_FLOOR_S, ANSWER_PER_REFERENCE * cost.answer_s))
