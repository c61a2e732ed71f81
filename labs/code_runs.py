"""Grading a student's own controller: the plant stays here, the code runs in the sandbox.

Every scenario of the task (visible and hidden) is a row of one
:class:`~sim.rigs.fractional.stepwise.FractionalStepper`; each control period the grader
senses every row, sends the K rows of measurements to the student's
sandboxed ``Controller`` in one message, checks and applies the K volts it
gets back, and records the rows exactly as the fused kernel would. The
child is handed each scenario's sample period, the rig's output limits and
the settings the task lists, never a seed, a load or a true state: knowing
the grader's code, a student still cannot read the hidden scenarios, and the
score is computed from the parent's own traces.

A task's baseline (the built-in law beside the student's, as AFC off) runs
in the fused kernel on the same noise.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

import sandbox
from sim.rigs import RIGS
from sim.rigs.fractional.stepwise import FractionalStepper
from sim.settings import Value, Values
from sim.trace import Trace

from .errors import GraderError
from .runs import ScenarioRun
from .sheet import LabSheet, Scenario, Task

#: CPU the student's code may spend per scenario-step (s): 50× what a PID in Python takes, so only a
#: runaway spends it; plus a fixed allowance for loading (numpy's import).
CPU_PER_STEP_S = 50e-6
CPU_FIXED_S = 5


class Controller(Protocol):
    """Either backend of :mod:`sandbox`: every row's measurements ``(K, len(FIELDS))`` in, its volts ``(K,)`` out."""

    def step(self, measurements: np.ndarray) -> np.ndarray: ...


def controller_params(sample_period_s: Value, dac_range_v: float,
                      shown: Mapping[str, Value] | None = None) -> dict[str, Any]:
    """What a controller's ``reset(params)`` receives: its period, the rig's output limits and the settings it
    is shown (a task's; none on a live rig). Never a seed, a load or a true state."""
    return {"sample_period_s": sample_period_s, "u_min_v": -dac_range_v, "u_max_v": dac_range_v, **(shown or {})}


def reset_params(task: Task, setup: Mapping[str, Value], dac_range_v: float) -> dict[str, Any]:
    """What scenario ``setup``'s ``reset(params)`` receives: the period, the limits and the task's settings."""
    return controller_params(setup["rig.sample_period_s"], dac_range_v, {path: setup[path] for path in task.params})


def limits_for(n_steps: int, k: int) -> sandbox.Limits:
    return sandbox.Limits(cpu_s=int(CPU_FIXED_S + CPU_PER_STEP_S * n_steps * k) + 1)


def _traces(out: np.ndarray, columns: tuple[str, ...], units: dict[str, str]) -> list[Trace]:
    by_column = np.ascontiguousarray(out.transpose(0, 2, 1))
    return [Trace({name: by_column[i, j] for j, name in enumerate(columns)}, units) for i in range(out.shape[0])]


def step_code(controller: Controller, stepper: FractionalStepper, n_steps: int, out: np.ndarray | None = None,
              may_step: Callable[[int], bool] | None = None) -> np.ndarray:
    """``n_steps`` periods of every row, ``controller`` outside: the rows (into ``out`` if given).

    The one loop of the grader and of a live rig driven by code. ``may_step(k)``, asked before period ``k``,
    may end the stepping there (a live rig's real-time budget). The periods not stepped, because it said no
    or because the controller faulted, are NaN; the fault (:class:`sandbox.ControllerFault`) is raised on.
    """
    if out is None:
        out = np.empty((stepper.n_sessions, n_steps, len(RIGS["fractional"].columns)))
    for k in range(n_steps):
        if may_step is not None and not may_step(k):
            out[:, k:] = np.nan
            break
        try:
            out[:, k] = stepper.actuate(controller.step(stepper.sense()))
        except sandbox.ControllerFault:
            out[:, k:] = np.nan
            raise
    return out


@dataclass(frozen=True)
class _Plant:
    """A code task's scenarios ready to be driven: the stepper, each row's ``reset`` parameters, the run's length."""

    stepper: FractionalStepper
    params: list[dict[str, Any]]
    dac_v: float
    n_steps: int
    seeds: list[int]


def _plant(sheet: LabSheet, task: Task, setups: list[tuple[Scenario, Values]], noise_seed: int) -> _Plant:
    assert task.run is not None
    rig = RIGS[sheet.rig]
    configs = [rig.config(v) for _, v in setups]
    periods = {c.rig.sample_period_s for c in configs}
    ranges = {c.rig.daq.dac_range_v for c in configs}
    if len(periods) != 1 or len(ranges) != 1:
        raise GraderError(f"{sheet.id}/{task.id}: scenarios must share one control period and output range")
    dt, dac = periods.pop(), ranges.pop()
    seeds = [noise_seed, *(sc.seed for sc, _ in setups)]
    # The same generator as a setup task's run: a law that is the built-in's gets the built-in's grade.
    stepper = FractionalStepper(configs, np.random.default_rng(seeds))
    return _Plant(stepper, [reset_params(task, v, dac) for _, v in setups], dac,
                  int(round(task.run.duration_s / dt)), seeds)


def run_code(sheet: LabSheet, task: Task, code: str, setups: list[tuple[Scenario, Values]],
             noise_seed: int, trusted: bool = False,
             limits: sandbox.Limits | None = None) -> tuple[list[ScenarioRun], str]:
    """Every scenario driven by the student's code; (runs, what the code printed).

    Raises :class:`sandbox.ControllerFault` when the code fails (the caller
    says how that is graded) and :class:`sandbox.SandboxUnavailable` where it
    cannot run. ``trusted`` runs it in this process: the instructor's
    reference code only. ``limits``: the sandbox's (a grade's come from
    :func:`.code_budget.code_limits`); by default the CPU budget of :func:`limits_for`.
    """
    assert task.run is not None
    rig = RIGS[sheet.rig]
    plant = _plant(sheet, task, setups, noise_seed)
    n_steps, dac = plant.n_steps, plant.dac_v
    controller: sandbox.TrustedController | sandbox.SandboxedController
    if trusted:
        controller = sandbox.TrustedController(code, plant.params, (-dac, dac))
    else:
        controller = sandbox.SandboxedController(code, plant.params, (-dac, dac),
                                                 limits or limits_for(n_steps, len(setups)))
    with controller:
        out = step_code(controller, plant.stepper, n_steps)
    units = dict(rig.units)
    traces = _traces(out, rig.columns, units)
    baselines: list[Trace | None] = [None] * len(setups)
    if task.run.baseline:
        rows = [rig.settings.validate(dict(task.run.baseline), base=v) for _, v in setups]
        batch = rig.batch([rig.config(v) for v in rows], np.random.default_rng(plant.seeds))
        baselines = list(_traces(batch.advance(n_steps), rig.columns, units))
    runs = [ScenarioRun(sc, values, traces[i], baselines[i]) for i, (sc, values) in enumerate(setups)]
    return runs, controller.output
