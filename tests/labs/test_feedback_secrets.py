"""What a student reads of their grade never gives away the answer.

A check against a truth the student must find themselves (their rig's
hidden motor gain, the cell's natural frequency, the answer to a
computation) says whether they are within what was asked — not the truth,
not the band around it, not their distance from it: with any of those, one
wrong answer (or two distances) would give the right one. A truth the
student knows already (the load they asked to emulate) is shown beside
their result. The instructor's copy of the grade keeps every number; after a
deadline the student's does too.
"""

from __future__ import annotations

import importlib
import json

import pytest

import labs
from labs.builtin import LABS
from labs.grading import keeps_secret

from .conftest import grade

STUDENT = "ada"
#: (lab, task) → a wrong answer (recording tasks use the reference's window: the target is what matters).
WRONG = {
    ("sampling", "longest_period"): {"period_s": 0.5},
    ("sampling", "alias"): {"alias_hz": 900.0},
    ("sampling", "encoder_velocity"): {"resolution_rad_s": 1.0},
    ("sampling", "adc_bits"): {"lsb_nm": 1.0},
    ("system_id", "motor"): {"K": 2.0, "tau": 0.5},
    ("loadcell_calibration", "natural_frequency"): {"frequency_hz": 1.0},
    ("loadcell_calibration", "calibration"): {"gain_nm_per_count": 0.01, "offset_counts": 0.0,
                                              "oz_in_per_count": 1.4161},
    ("loadcell_calibration", "cell"): {"gain_error_pct": -4.44, "offset_v": 0.0777, "nonlinearity_pct_fs": 0.0333,
                                       "hysteresis_pct_fs": 0.0555},
    ("system_id", "brake"): {"k_brake": 1.0},
}


def _secret_tasks() -> list[tuple[str, str]]:
    return [(lab, t.id) for lab in LABS for t in labs.builtin_sheet(lab).tasks
            if t.feedback != "score_only" and any(keeps_secret(c) for c in t.checks)]


def _answer(lab: str, task: str):
    if (lab, task) in WRONG:
        return WRONG[(lab, task)], None
    ref = importlib.import_module(f"labs.builtin.{lab}.reference")
    rec = getattr(ref, "recording", None)
    return ref.answer(task, STUDENT), rec(task, STUDENT) if rec else None


def _numbers(x: float) -> set[str]:
    return {f"{x:.3g}", f"{x:.4g}", f"{x:g}", repr(x)}


def test_every_built_in_task_that_compares_with_a_hidden_truth_is_covered():
    # A new such task joins this file's checks (its wrong answer above, or its reference's recording).
    assert set(_secret_tasks()) >= set(WRONG)
    assert ("loadcell_calibration", "tap") in _secret_tasks()


@pytest.mark.parametrize(("lab", "task"), _secret_tasks())
def test_the_students_view_holds_the_verdict_not_the_truth(lab, task):
    answer, recording = _answer(lab, task)
    raw = grade(lab, task, STUDENT, answer, recording).to_json()
    sheet_task = labs.builtin_sheet(lab).task(task)
    seen = labs.visible(raw, sheet_task, past_deadline=True)
    checks = {c.name: c for c in sheet_task.checks}
    for full, shown in zip(raw["checks"], seen["checks"], strict=True):
        hidden = [sc.name for sc in sheet_task.run.scenarios if sc.hidden] if sheet_task.run else []
        # A hidden scenario is never named to the student, in any check (labs.feedback).
        assert not any(name in json.dumps(shown) for name in hidden), shown
        if not keeps_secret(checks[full["name"]]):
            same = ("scenario", "feedback")
            assert {k: v for k, v in shown.items() if k not in same} == {k: v for k, v in full.items() if k not in same}
            if not any(name in full["scenario"] for name in hidden):
                assert shown == full
            continue
        assert shown["target"] is None and shown["low"] is None and shown["high"] is None
        assert shown["passed"] == full["passed"] and shown["points"] == full["points"]
        # The value shown, if any, is the student's own answer, echoed.
        if shown["value"] is not None:
            assert full["metric"] == "answer" and shown["value"] == full["value"]
        text = json.dumps({k: v for k, v in shown.items() if k != "value"})
        # A band around the truth is the truth; a limit on a distance (at most 3 % off) is the sheet's, public.
        for secret in (full["target"], full["low"], full["high"]) if full["target"] is not None else ():
            assert not any(n in text for n in _numbers(secret)), (secret, text)
        if shown["asked"] == "met":  # a count of tolerances: the label says the condition, the verdict answers it
            assert shown["feedback"].endswith(": yes" if full["passed"] else ": no"), shown["feedback"]
            continue
        verdict = "within" if full["passed"] else ("not within" if "within" in shown["asked"] else "more than")
        assert verdict in shown["feedback"] and "true value" in shown["feedback"], shown["feedback"]


def test_two_wrong_motor_gains_do_not_pin_down_the_true_one():
    """With the model's error shown, two guesses give K₀; the student's view shows neither distance."""
    sheet = labs.builtin_sheet("system_id")
    task = sheet.task("motor")
    v = labs.variant_setup(sheet, STUDENT)
    true_k, true_tau = v["rig.motor.gain_rad_s_per_v"], v["rig.motor.time_constant_s"]
    for guess in (1.2, 1.9):
        raw = grade("system_id", "motor", STUDENT, {"K": guess, "tau": true_tau}).to_json()
        (model_raw,) = raw["checks"]
        assert model_raw["value"] == pytest.approx(abs(guess - true_k) / true_k * 100 / 3)  # the instructor's copy
        (seen,) = labs.visible(raw, task, True)["checks"]
        assert seen["value"] is None and not any(n in seen["feedback"] for n in _numbers(model_raw["value"]))
        # The label says the condition; the verdict answers it (not "more than 1 off", a count of tolerances).
        assert seen["feedback"] == "K within 3 % and τ within 5 %: no"


def test_the_inertia_a_student_emulates_is_their_own_spec_and_is_shown_to_them():
    """load_emulation's felt inertia is compared with the student's spec — the load they were asked to emulate,
    printed on their task — so the target is in their copy of the grade: a spec is to meet, not to find."""
    sheet = labs.builtin_sheet("load_emulation")
    task = next(t for t in sheet.tasks if any(c.name == "felt inertia" for c in t.checks))
    ref = importlib.import_module("labs.builtin.load_emulation.reference")
    raw = grade("load_emulation", task.id, STUDENT, ref.answer(task.id, STUDENT)).to_json()
    felt = [c for c in labs.visible(raw, task, True)["checks"] if c["name"] == "felt inertia"]
    asked = labs.task_specs(sheet, task, STUDENT)["inertia"]
    assert felt and all(c["target"] == asked and c["value"] is not None for c in felt)
    assert all(f"{asked:.4g} kg·m² ± 2 %" in c["feedback"] for c in felt)


def test_after_the_deadline_the_student_sees_every_number():
    sheet = labs.builtin_sheet("sampling")
    raw = grade("sampling", "longest_period", STUDENT, {"period_s": 0.5}).to_json()
    # Every number, and the variant; the seeds of the draw never (labs.feedback).
    shown = {**raw, "provenance": {k: v for k, v in raw["provenance"].items() if k != "seeds"}}
    assert labs.visible(raw, sheet.task("longest_period"), True, truths_shown=True) == shown
