"""pid_tuning's speed specification can be met on every student's motor, and the reference gains meet it.

Each student's motor gain K and time constant τ are drawn within ±10 % of
1.52 (rad/s)/V and 1.01 s. A step's rise is bounded by physics: at the
DAC's full 10 V the speed goes as 10·K·(1 − e^(−t/τ)), so the hidden step
must reach its ±2 % band well inside the 0.8 s settling spec on the slowest
motor (low K, long τ) — version 1's 7 rad/s step did not (0.77 s at full
voltage), and about one student in twelve could not pass whatever the gains.
"""

from __future__ import annotations

import math

import pytest

import labs
from labs.builtin.pid_tuning.reference import ANSWERS

from .many import full_marks, grade_setup_many, students

SHEET = labs.builtin_sheet("pid_tuning")
FULL_V = 10.0
SETTLING_S = 0.8


def _steps(task_id: str) -> list[float]:
    task = SHEET.task(task_id)
    assert task.run is not None
    base = dict(task.run.base)["reference.amplitude"]
    return [float(dict(sc.changes).get("reference.amplitude", base)) for sc in task.run.scenarios]


def _full_voltage_rise_s(k: float, tau: float, step: float) -> float:
    """Time to the lower edge of the ±2 % band at full voltage from rest (inf if it never gets there)."""
    top = FULL_V * k
    target = 0.98 * step
    return math.inf if target >= top else -tau * math.log(1.0 - target / top)


def _slowest(n: int = 400, keep: int = 3) -> list[str]:
    """Of ``n`` student names, the ``keep`` whose motors rise slowest to the largest step."""
    largest = max(_steps("speed_step"))

    def rise(name: str) -> float:
        v = labs.variant_setup(SHEET, name)
        return _full_voltage_rise_s(v["rig.motor.gain_rad_s_per_v"], v["rig.motor.time_constant_s"], largest)
    return sorted((f"student-{i}" for i in range(n)), key=rise, reverse=True)[:keep]


@pytest.mark.parametrize("task_id", ["speed_step", "speed_code"])
def test_every_step_is_reachable_within_the_spec_on_the_slowest_motor_of_the_range(task_id):
    slowest_k, slowest_tau = 1.52 * 0.9, 1.01 * 1.1
    for step in _steps(task_id):
        # At most three quarters of the settling time at full voltage: the rest is for the PI to brake in.
        assert _full_voltage_rise_s(slowest_k, slowest_tau, step) < 0.8 * SETTLING_S, step


@pytest.mark.parametrize("task_id", ["speed_step", "load_step", "derivative_filter"])
def test_the_reference_gains_get_full_marks_on_the_slowest_drawn_motors(task_id):
    for name in _slowest():
        g = labs.grade(SHEET, task_id, name, ANSWERS[task_id])
        assert g.score == 1.0, (name, [(c.name, c.scenario, c.value) for c in g.checks if not c.passed])


def test_the_position_reference_meets_the_spec_on_400_drawn_variants():
    """Version 2's reference (PD 4/2) missed the 1 % steady-state error on 58 of 400 variants: every
    variant drawn, not three students, is the claim ``reference.py`` makes."""
    results = grade_setup_many("pid_tuning", "position_step", students(400), lambda s: ANSWERS["position_step"])
    misses = {s: [(c.name, c.scenario, c.value) for c in r if not c.passed] for s, r in results.items()}
    assert full_marks(results) == 1.0, {s: m for s, m in misses.items() if m}
