"""Load emulation discriminates: plausible wrong LV gains fail with the feedback that says why.

The reference gains get full marks on several students' variants (the triads
test that); here each wrong answer is one a student would try, and the check
it must fail is the physics of why it is wrong.
"""

from __future__ import annotations

import pytest

import labs
from labs.builtin.load_emulation import reference as REF

from ..conftest import STUDENTS, failed, grade


def _lv(kw: float, kt: float = 0.0, g: float = 1.2) -> dict:
    return {"setup": {"controller": {"lv": {"speed_gain_per_s": kw, "angle_gain_per_s2": kt, "g_hat_factor": g}}}}


#: (task, gains, phrases at least one failed check's feedback must hold, what it is)
WRONG = [
    ("inertia", _lv(0.0), ["Speed error"], "zero gains: the speed lost in the kick never comes back"),
    ("inertia", {"setup": {"controller": {"lv": {}}}}, ["came back with a time constant"],
     "the defaults (K_ω 50/s): not the recovery asked"),
    ("backlash", {"setup": {"controller": {"lv": {}}}}, ["Speed error"], "the defaults: the speed lags the real shaft"),
    ("inertia", _lv(1.0), ["Speed error"], "K_ω too low: back in seconds, not in the 0.2 s allowed"),
    ("inertia", _lv(40000.0), ["The drive feels J"], "K_ω·period of 4: the loop rings, the drive feels less"),
    ("inertia", _lv(200.0, 2000.0), ["Speed error", "The drive feels J"],
     "an angle gain on an inertia chases the lost angle and saturates the load machine again"),
    ("backlash", _lv(0.0), ["Speed error", "Angle error"], "zero gains: the angle drifts, the gap moves"),
    ("backlash", _lv(20000.0), ["Shaft torque error"], "K_ω far too high: the load machine rings"),
    ("backlash", _lv(50.0, 0.0, 50.0), ["Speed error", "Shaft torque error"],
     "ĝ fifty times the true gain: each period closes only 2 % of the acceleration gap"),
]


@pytest.mark.parametrize(("task", "answer", "phrases", "why"), WRONG, ids=[w[3] for w in WRONG])
def test_a_plausible_wrong_gain_gets_the_specific_feedback(task, answer, phrases, why):
    # The student's own load set up right: only the gains are wrong.
    answer = {"setup": {**answer["setup"], "load": REF.answer(task, "ada")["setup"]["load"]}}
    g = grade("load_emulation", task, "ada", answer)
    assert g.score < 1.0, why
    for phrase in phrases:
        assert any(phrase in f and "asked" in f for f in failed(g)), (phrase, failed(g))


def test_zero_gains_fail_the_inertia_on_every_variant_by_a_wide_margin():
    for student in STUDENTS:
        answer = REF.answer("inertia", student)
        answer["setup"]["controller"]["lv"]["speed_gain_per_s"] = 0.0
        g = grade("load_emulation", "inertia", student, answer)
        speed = [c for c in g.checks if c.name == "speed error"]
        assert all(not c.passed and c.value > 10 * c.high for c in speed), [c.feedback for c in speed]


def test_the_felt_inertia_is_the_students_own_spec_for_the_reference_gains(student):
    sheet = labs.builtin_sheet("load_emulation")
    task = sheet.task("inertia")
    asked = labs.task_specs(sheet, task, student)["inertia"]
    g = grade("load_emulation", "inertia", student, REF.answer("inertia", student))
    felt = [c for c in g.checks if c.name == "felt inertia"]
    assert len(felt) == 2 and all(c.target == pytest.approx(asked) for c in felt)
    assert all(abs(c.value / asked - 1.0) < 0.01 for c in felt), [c.feedback for c in felt]
    assert "The drive feels J = " in felt[0].feedback


@pytest.mark.parametrize("kw", [50.0, 100.0, 200.0, 333.0])
def test_the_recovery_after_the_kick_is_one_over_the_speed_gain(kw):
    """Once the load machine stops saturating, |ω − ω_ideal| decays as e^(−K_ω t): the graded time constant
    is 1/K_ω (within the 5 % the sheet allows) for any inertia, on the visible kick and the hidden one."""
    for student in STUDENTS[:2]:
        answer = REF.setup_for("inertia", {"inertia": 0.07, "recovery": 1.0 / kw}, kw)
        g = grade("load_emulation", "inertia", student, answer)
        recovery = [c for c in g.checks if c.name == "recovery"]
        assert len(recovery) == 2 and all(abs(c.value * kw - 1.0) < 0.03 for c in recovery), \
            [c.feedback for c in recovery]


def test_a_classmates_setup_emulates_their_load_not_mine():
    """The whole setup copied: the load is the classmate's and so is the recovery — both checks fail."""
    sheet = labs.builtin_sheet("load_emulation")
    task = sheet.task("inertia")
    me, them = "ada", next(s for s in STUDENTS if s != "ada" and abs(
        labs.task_specs(sheet, task, s)["inertia"] / labs.task_specs(sheet, task, "ada")["inertia"] - 1) > 0.05
        and abs(labs.task_specs(sheet, task, s)["recovery"] / labs.task_specs(sheet, task, "ada")["recovery"] - 1)
        > 0.1)
    g = grade("load_emulation", "inertia", me, REF.answer("inertia", them))
    assert {c.name for c in g.checks if not c.passed} >= {"felt inertia", "recovery"}
    assert grade("load_emulation", "inertia", me, REF.answer("inertia", me)).score == 1.0
    backlash = grade("load_emulation", "backlash", me, REF.answer("backlash", them))
    assert {c.name for c in backlash.checks if not c.passed} >= {"stiffness", "gap"}
