"""nonlinear (version 3): each scheme's settings must be the student's own — their load's frequency (AFC),
their reference's period (RC, a spec), their motor (ACFC, SPALC), their amplitude (SPALC, a spec), their
pendulum's weight (SMC). An honest student who measures on their own bench passes; a classmate's answer and
the bench's defaults do not. The reference's full marks on the same students are the triads' (test_triads).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import labs
from labs import audit_runs
from labs.builtin.nonlinear import honest as H
from labs.builtin.nonlinear import reference as R
from labs.submissions import parse_setup

from ..conftest import STUDENTS

SHEET = labs.builtin_sheet("nonlinear")
SETUP_TASKS = ("afc", "rc", "acfc", "spalc", "smc")


def _honest(task_id: str, student: str, i: int):
    specs = labs.task_specs(SHEET, SHEET.task(task_id), student)
    answer, _ = H.honest(task_id, labs.variant_setup(SHEET, student), np.random.default_rng(i), specs=specs)
    return answer


def _own_miss(task_id: str, student: str, answer) -> float:
    """How far ``answer``'s student-specific setting is from ``student``'s own, in the unit the scheme feels
    (the bench's default where the answer leaves it)."""
    bench = labs.variant_setup(SHEET, student)
    specs = labs.task_specs(SHEET, SHEET.task(task_id), student)
    mine = parse_setup(SHEET, SHEET.task(task_id), answer, bench)
    if task_id == "afc":  # rad/s
        return abs(mine["controller.afc.omega_rad_s"] - bench["load.profile.omega_rad_s"])
    if task_id == "rc":  # s of memory
        return abs(mine["controller.rc.period_s"] - R.rc_memory_s(specs["omega"]))
    if task_id == "spalc":  # rad of trajectory
        return abs(mine["controller.spalc.trajectory_period_rad"] - 4 * specs["amplitude"])
    if task_id == "smc":  # V of gravity
        return abs(mine["controller.smc.kc"] - bench["load.pendulum.gain_v"])
    # acfc: the model's inertia m = τ/K, relative (what the observer's gain is divided by)
    m = bench["rig.motor.time_constant_s"] / bench["rig.motor.gain_rad_s_per_v"]
    return abs(mine["controller.plant_time_constant_s"] / mine["controller.plant_gain"] / m - 1)


#: A miss the scheme is measured to fail at (the sheet's comments): AFC 0.015 rad/s, RC 0.05 s, SPALC 0.5 rad
#: (its learning is robust to a few tenths), SMC 0.05 V, ACFC's model inertia 10 %.
FAR = {"afc": 0.02, "rc": 0.06, "spalc": 0.6, "smc": 0.06, "acfc": 0.1}


@pytest.mark.parametrize("task_id", SETUP_TASKS)
def test_an_honest_student_passes_and_a_classmates_answer_and_the_defaults_do_not(task_id):
    task = SHEET.task(task_id)
    n = len(STUDENTS)
    honest = [(s, _honest(task_id, s, i)) for i, s in enumerate(STUDENTS)]
    # Student i's reference, handed in by student i + 1 (their own bench, their own spec).
    copies = [(STUDENTS[(i + 1) % n], R.answer(task_id, s)) for i, s in enumerate(STUDENTS)]
    defaults = [(s, {"setup": {}}) for s in STUDENTS]
    wrong = [(s, a) for s, a in copies + defaults if _own_miss(task_id, s, a) > FAR[task_id]]
    assert len(wrong) >= n  # most are that far: the draws are continuous and wide
    scores = audit_runs.scores(SHEET, task, honest + wrong)
    assert list(scores[:n]) == [1.0] * n, scores
    assert all(x < 1.0 for x in scores[n:]), scores


def test_the_honest_measurements_are_the_benchs_own_to_what_the_schemes_need():
    """ω₁ to 0.005 rad/s (AFC needs about 0.01), the pendulum's weight to 0.01 V (law 3 leaves x₁ = Δ rad:
    0.05 rad asked), K to 1 % and τ to 3 % (a 1 ms sample and the tachometer's noise)."""
    for i, s in enumerate(STUDENTS):
        bench = labs.variant_setup(SHEET, s)
        rng = np.random.default_rng(i)
        assert H.measured_omega(bench, rng) == pytest.approx(bench["load.profile.omega_rad_s"], abs=0.005)
        assert H.measured_pendulum_gain(bench, rng) == pytest.approx(bench["load.pendulum.gain_v"], abs=0.01)
        k, tau = H._identify(bench, rng)
        assert k == pytest.approx(bench["rig.motor.gain_rad_s_per_v"], rel=0.01)
        assert tau == pytest.approx(bench["rig.motor.time_constant_s"], rel=0.03)


def test_each_student_draws_their_own_spec_and_it_sets_their_reference():
    rc, spalc = SHEET.task("rc"), SHEET.task("spalc")
    omegas = [labs.task_specs(SHEET, rc, s)["omega"] for s in STUDENTS]
    amplitudes = [labs.task_specs(SHEET, spalc, s)["amplitude"] for s in STUDENTS]
    assert len(set(omegas)) == len(set(amplitudes)) == len(STUDENTS)
    # No period whose whole multiple is the bench's 20 s memory (a default that would learn): 6.9–9.7 s.
    assert all(6.9 < 2 * math.pi / w < 9.8 for w in omegas)
    # No amplitude whose cycle is the bench's 8π trajectory period.
    assert all(4 * a < 8 * math.pi - 1.0 for a in amplitudes)
    assert {"reference.omega_rad_s", "reference.amplitude"} <= {*SHEET.task_locked_paths(rc),
                                                                 *SHEET.task_locked_paths(spalc)}


def test_rc_learns_its_reference_best_with_the_memory_one_period_less_the_filters_lag():
    """q(s) = ωc/(s + ωc) delays what it passes by about 1/ωc: the memory P − 1/ωc brings the stored error
    back one whole period later, and the error at ω falls far below what a memory 0.1 s off leaves."""
    task = SHEET.task("rc")
    student = STUDENTS[0]
    omega = labs.task_specs(SHEET, task, student)["omega"]
    best = R.rc_memory_s(omega)
    answers = [{"setup": {"controller": {"rc": {"period_s": m, "cutoff_rad_s": R.RC_CUTOFF_RAD_S, "gain": 1.0}}}}
               for m in (best, best - 0.1, best + 0.1)]
    g = [labs.grade(SHEET, "rc", student, a) for a in answers]
    at_omega = [next(c.value for c in x.checks if c.name == "decay at ω") for x in g]
    assert at_omega[0] < 0.04 < min(at_omega[1:])
    assert g[0].score == 1.0 and g[1].score < 1.0 and g[2].score < 1.0
