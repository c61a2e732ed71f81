"""pid_tuning's specifications: each student's own, met by the reference and by an honest student on their own
motor, and not by a classmate's gains.

Every task draws its numbers per student (an overshoot and a rise time, a brake step with the angle the
shaft may lose and the dip, a Kd with a noise budget), so one set of gains cannot pass everyone as version
3's PI (12, 50) did. The physics the tasks rest on is checked first: the design model's step is
python-control's, and the rig's; a PI's lost angle under a load step is load/Ki whatever the motor; the
fastest rise asked is within reach at the DAC's full voltage on the slowest motor of the range.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

import labs
from labs.audit import students
from labs.audit_runs import blind_answers, scores
from labs.builtin.pid_tuning import design as D
from labs.builtin.pid_tuning import reference as R
from labs.builtin.pid_tuning.honest import honest
from labs.builtin.pid_tuning.work import bench_runs

SHEET = labs.builtin_sheet("pid_tuning")
TASKS = ("speed_step", "position_step", "load_step", "derivative_filter", "speed_code")
SETUP_TASKS = TASKS[:4]
FULL_V = 10.0
#: Variants each claim is graded on here (the audit's figures are on 40, docs/lab-audit.md).
N = 12


def _full(task_id: str, pairs: list[tuple[str, dict]]) -> np.ndarray:
    """Full marks (bool) of each (student, answer), every pair's scenarios in one batch."""
    return scores(SHEET, SHEET.task(task_id), pairs, seed=5) >= 1.0 - 1e-12


@pytest.mark.parametrize(("kp", "ki", "kd"), [(3.0, 6.0, 0.0), (1.5, 4.0, 0.0), (4.5, 13.0, 0.2)])
def test_the_design_models_step_is_python_controls(kp, ki, kd):
    """The model's closed loop, K(Kp s + Ki)(s + N) over its characteristic polynomial with the tachometer's
    lag, is the same system python-control builds from the blocks: plant, lag, PI on the error, filtered
    derivative on the measurement."""
    plant, g = D.Plant(1.52, 1.01), D.Gains(kp, ki, kd, 50.0)
    t, y = D.step_response(plant, g, 3.0)
    s = ct.tf("s")
    p = 1.52 / (1.01 * s + 1) / (0.007 * s + 1)
    loop = ct.feedback(p * (kp + ki / s), 1 + kd * 50.0 * s / (s + 50.0) / (kp + ki / s))
    _, y_ct = ct.step_response(loop, T=t)
    np.testing.assert_allclose(y, y_ct, atol=1e-6)


def test_the_design_models_step_is_the_rigs_within_the_tachometers_noise():
    """On the noise-free rig (the DAC's and tachometer's quantisation still in), a linear PI step's overshoot
    is the model's within 0.3 points and its rise within 3 ms (the model leaves out the half-period of the
    hold and the amplifier)."""
    bench = {**labs.variant_setup(SHEET, "ada"), "rig.tach.noise_rad_per_s": 0.0}
    plant = R.true_plant(bench)
    g = D.Gains(3.0, 6.0)
    (tr,) = bench_runs("speed_step", bench, {}, g.setup(), np.random.default_rng(0))
    os_b, tr_b = D.step_metrics(tr["t"][200:] - 0.2, tr["velocity"][200:], 2.0)
    os_m, tr_m = D.model_metrics(*D.step_response(plant, g, 3.0))
    assert os_b == pytest.approx(os_m, abs=0.3)
    assert tr_b == pytest.approx(tr_m, abs=0.003)


@pytest.mark.parametrize("ki", [15.0, 40.0])
def test_a_pis_lost_angle_under_a_load_step_is_the_load_over_ki(ki):
    """The integrator must end holding the load's volts: Ki·∫e dt = load, so ∫e dt = load/Ki on every motor
    (within the tachometer's noise integrated over 2.5 s, a few tenths of a percent)."""
    for name in ("ada", "bo.chen"):
        specs = labs.task_specs(SHEET, SHEET.task("load_step"), name)
        g = labs.grade(SHEET, "load_step", name, D.Gains(4.0, ki).setup())
        lost = [c.value for c in g.checks if c.name == "lost angle"]
        assert lost and all(v == pytest.approx(specs["load"] / ki, rel=0.005) for v in lost), (name, lost)


def test_the_fastest_rise_asked_is_within_reach_at_full_voltage_on_the_slowest_motor():
    """At 10 V the speed goes as 10·K·(1 − e^(−t/τ)): the slowest motor of the range (K 1.37, τ 1.11 s)
    rises from 10 % to 90 % of the 2 rad/s step in well under the 0.2 s the fastest spec asks."""
    k, tau, step = 1.52 * 0.9, 1.01 * 1.1, 2.0

    def reach(frac: float) -> float:
        return -tau * math.log(1.0 - frac * step / (FULL_V * k))
    assert reach(0.9) - reach(0.1) < 0.75 * SHEET.task("speed_step").specs[1].low


@pytest.mark.parametrize("task_id", TASKS)
def test_the_reference_meets_its_students_spec_on_every_variant_drawn(task_id):
    group = students("ref", N, 0)
    full = _full(task_id, [(s, R.answer(task_id, s)) for s in group])
    assert full.all(), [s for s, ok in zip(group, full, strict=True) if not ok]


@pytest.mark.parametrize("task_id", TASKS)
def test_an_honest_student_meets_their_own_spec(task_id):
    """Identify on the bench, design on the model, try and correct twice: full marks."""
    group = students("honest", N, 0)
    answers = [honest(task_id, labs.variant_setup(SHEET, s), np.random.default_rng([7, i]),
                      specs=labs.task_specs(SHEET, SHEET.task(task_id), s))[0] for i, s in enumerate(group)]
    full = _full(task_id, list(zip(group, answers, strict=True)))
    assert full.all(), [s for s, ok in zip(group, full, strict=True) if not ok]


@pytest.mark.parametrize("task_id", TASKS)
def test_a_classmates_answer_fails_your_spec(task_id):
    """Student i's reference, submitted by student i + 1: two independent two-sided specs (or a Ki to ±4 %)
    leave it about 2 % of passing (docs/lab-audit.md), so none of these does."""
    group = students("copy", N, 0)
    pairs = [(group[(i + 1) % N], R.answer(task_id, s)) for i, s in enumerate(group)]
    assert not _full(task_id, pairs).any()


@pytest.mark.parametrize("task_id", SETUP_TASKS)
def test_the_benchs_defaults_and_textbook_gains_fail(task_id):
    """The blind guesses the audit tries: the bench untouched and PID 10/0/0, 10/10/0, 10/10/0.1 (on
    derivative_filter the last sets a Kd the task sets itself: a format error, no marks)."""
    group = students("blind", N, 0)
    for _, answer in blind_answers(SHEET.task(task_id)):
        assert not _full(task_id, [(s, answer) for s in group]).any(), answer
