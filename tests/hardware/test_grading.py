"""A lab task graded on the emulated board gets the grade it gets on the simulator, for the same answer.

The pid_tuning lab's speed step, its instructor's answer for one student's specs designed on the nominal
rig (the emulator's physics are the nominal parameters; a student's variant is randomised by ±10 %), its
visible scenario, every check of the task judged by the lab's own metrics on the two traces.
"""

from __future__ import annotations

import numpy as np
import pytest

import labs
from hardware import connect
from labs.builtin.pid_tuning.reference import on_bench
from labs.checks import judge
from labs.metrics import METRICS, Context
from labs.runs import scenario_setups
from sim import simulate
from sim.rigs import RIGS
from sim.rigs.fractional.batch import COLUMNS, UNITS
from sim.trace import Trace

from .conftest import TOLERANT, collect


def test_the_speed_step_task_grades_the_same_on_the_board_as_on_the_simulator(emulator):
    sheet = labs.builtin_sheet("pid_tuning")
    task = next(t for t in sheet.tasks if t.id == "speed_step")
    rig = RIGS[sheet.rig]
    specs = labs.task_specs(sheet, task, "anyone")
    nominal = rig.validate(dict(sheet.fixes))
    student = rig.validate(on_bench("speed_step", nominal, specs)["setup"], base=nominal)
    scenario, values = scenario_setups(sheet, task, student, specs)[0]
    assert not scenario.hidden
    config = rig.config(values)
    n = int(round(task.run.duration_s / config.rig.sample_period_s))
    simulated = simulate(config, task.run.duration_s, seed=scenario.seed)
    with connect(emulator.address, config, **TOLERANT) as board:
        rows = collect(board, n)[:n]
    measured = Trace.from_array(COLUMNS, rows, UNITS)
    np.testing.assert_allclose(measured["t"], simulated["t"], atol=1e-12)
    results = {}
    for check in task.checks:
        value_sim, value_hw = (METRICS[check.metric].fn(Context(values, trace, specs=specs), **dict(check.args))
                               for trace in (simulated, measured))
        target = specs[check.spec] if check.spec is not None else None  # "anyone"'s own overshoot and rise
        results[check.name] = judge(check, value_sim, target), judge(check, value_hw, target)
    for name, (on_sim, on_board) in results.items():
        assert on_sim.passed and on_board.passed, (name, on_sim.feedback, on_board.feedback)
        assert on_board.points == on_sim.points
    # And the numbers behind them agree within what the tach's noise moves them.
    sim_o, hw_o = results["overshoot"][0].value, results["overshoot"][1].value
    # % of a 2 rad/s step: one tach code (9.8 mrad/s) is 0.49 %, the noise's σ 0.5 %; two codes apart at most.
    assert hw_o == pytest.approx(sim_o, abs=1.0)
    assert results["settling"][1].value == pytest.approx(results["settling"][0].value, abs=0.05)
    assert results["steady-state error"][1].value < 1.0
