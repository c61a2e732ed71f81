"""A task's specification drawn per student: their own numbers to meet, shown to them, so a classmate's answer
(tuned to another spec) fails and their own, worked out for their spec, passes.

The physics here: a proportional speed loop on K/(τs + 1) leaves a steady-state error of 1/(1 + K·kp), so a
student whose spec is an error of e % needs kp = (100/e − 1)/K — a gain that gives another student's e on
their own bench gives the wrong error.
"""

from __future__ import annotations

import pytest

import labs
from labs.feedback import visible

K = 1.52  # (rad/s)/V, the motor's gain (not randomised here: the spec is what differs)

SHEET = """---
id: p_spec
title: A P controller to a steady-state error of your own
version: 1
rig: fractional
seed: 17
fixes:
  rig.sample_period_s: 0.001
  rig.velocity_source: tach
  controller.kind: pid
tasks:
  - id: p_loop
    title: A proportional speed loop that leaves your error
    points: 10
    specs:
      sse: {range: [5, 25], unit: "%", label: Steady-state error}
      step: {range: [2, 6], unit: rad/s, label: Speed step, setting: reference.amplitude}
    submit:
      setup: {allowed: [controller.pid]}
    run:
      duration_s: 3.0
      base: {controller.loop: velocity, reference.kind: step, reference.amplitude: 4.0, reference.start_s: 0.2}
      scenarios:
        - {name: your step, seed: 1}
    checks:
      - {name: error, metric: steady_state_error_pct, args: {signal: velocity, tail_s: 1.0}, target: {spec: sse},
         tolerance: 10%, points: 8}
      - {name: step, metric: setting, args: {path: reference.amplitude}, target: {spec: step}, tolerance: 0.001,
         points: 2}
  - id: typed
    title: Type your error in
    points: 1
    specs:
      sse: {choices: [2, 4, 8], unit: "%"}
    submit:
      answer:
        e: {type: number, unit: "%"}
    checks:
      - {name: e, metric: answer, args: {field: e}, at_most: {spec: sse}, points: 1}
---
# P control to your own error
"""

SHEET_LINES = SHEET.splitlines()
STUDENTS = [f"s{i}" for i in range(12)]


@pytest.fixture(scope="module")
def sheet() -> labs.LabSheet:
    return labs.parse_sheet(SHEET, "p_spec.md")


def _gain_for(specs: dict[str, float]) -> dict:
    kp = (100.0 / specs["sse"] - 1.0) / K
    return {"setup": {"controller": {"pid": {"kp": kp, "ki": 0.0, "kd": 0.0}}}}


def test_each_student_draws_their_own_spec_within_its_range_to_three_figures(sheet):
    task = sheet.task("p_loop")
    drawn = [labs.task_specs(sheet, task, s) for s in STUDENTS]
    assert all(5 <= d["sse"] <= 25 and 2 <= d["step"] <= 6 for d in drawn)
    assert all(float(f"{d['sse']:.3g}") == d["sse"] for d in drawn)
    assert len({d["sse"] for d in drawn}) == len(STUDENTS)  # a continuous range: no two alike
    assert labs.task_specs(sheet, task, "s0") == drawn[0]  # stable: the same student, the same spec
    assert {labs.task_specs(sheet, sheet.task("typed"), s)["sse"] for s in STUDENTS} <= {2.0, 4.0, 8.0}
    keyed = labs.KeyedSource(b"server key", "1", "p_spec", "1.a")
    assert all(labs.task_specs(sheet, task, s, keyed) != d for s, d in zip(STUDENTS, drawn, strict=True))


def test_a_gain_worked_out_for_ones_own_spec_passes_and_a_classmates_fails(sheet):
    task = sheet.task("p_loop")
    own, copied = [], []
    for i, s in enumerate(STUDENTS[:6]):
        mine = labs.task_specs(sheet, task, s)
        g = labs.grade(sheet, "p_loop", s, _gain_for(mine))
        error = next(c for c in g.checks if c.name == "error")
        # The run's error is the spec's: 1/(1 + K kp) of the step, measured on the tachometer.
        assert error.value == pytest.approx(mine["sse"], rel=0.05)
        own.append(g.score)
        neighbour = labs.task_specs(sheet, task, STUDENTS[i + 1])
        if abs(neighbour["sse"] / mine["sse"] - 1) > 0.2:  # far enough apart that the copy must miss
            copied.append(labs.grade(sheet, "p_loop", s, _gain_for(neighbour)).score)
    assert own == [1.0] * 6
    assert copied and all(score <= 0.2 + 1e-9 for score in copied)


def test_a_spec_that_names_a_setting_sets_it_in_every_run(sheet):
    task = sheet.task("p_loop")
    mine = labs.task_specs(sheet, task, "s3")
    g = labs.grade(sheet, "p_loop", "s3", _gain_for(mine))
    step = next(c for c in g.checks if c.name == "step")
    assert step.value == mine["step"] != 4.0  # the base's 4 rad/s gave way to the student's own step
    assert g.provenance["specs"] == mine
    assert "reference.amplitude" in sheet.task_locked_paths(task)  # the grader sets it: the student cannot


def test_a_limit_from_a_spec_is_the_students_own_and_is_shown_to_them(sheet):
    task = sheet.task("typed")
    for s in STUDENTS[:6]:
        limit = labs.task_specs(sheet, task, s)["sse"]
        assert labs.grade(sheet, "typed", s, {"e": limit}).score == 1.0
        g = labs.grade(sheet, "typed", s, {"e": limit * 1.01})
        assert g.score == 0.0
        shown = visible(g.to_json(), task, past_deadline=False)["checks"][0]
        # A spec is the student's to meet, not a secret to find: the limit is in what they read.
        assert shown["high"] == limit and f"at most {limit:g} %" in shown["feedback"]


def test_an_exported_variant_carries_the_specs_it_was_graded_with(sheet):
    specs = labs.draw_specs(sheet, "s1")
    given = labs.GivenVariant({}, student="s1", specs=specs)
    answer = _gain_for(specs["p_loop"])
    assert labs.grade(sheet, "p_loop", "s1", answer, variant_source=given).checks[0].value == pytest.approx(
        labs.grade(sheet, "p_loop", "s1", answer).checks[0].value, rel=0.05)
    with pytest.raises(labs.SubmissionFormatError, match="no sse, step for task p_loop"):
        labs.grade(sheet, "p_loop", "s1", answer, variant_source=labs.GivenVariant({}, student="s1"))


def _line_of(text: str) -> int:
    return next(i for i, line in enumerate(SHEET_LINES, 1) if text in line)


@pytest.mark.parametrize(("change", "field", "message"), [
    ("target: {spec: sse}", "target", "no spec named 'ssx'"),
    ("sse: {range: [5, 25]", "specs.sse", "exactly one of range"),
    ("step: {range: [2, 6]", "specs.step.setting", "cannot take"),
])
def test_a_bad_spec_is_an_error_at_its_line(change, field, message):
    bad = {"target: {spec: sse}": SHEET.replace("target: {spec: sse}", "target: {spec: ssx}", 1),
           "sse: {range: [5, 25]": SHEET.replace("sse: {range: [5, 25],", "sse: {range: [5, 25], choices: [3],", 1),
           "step: {range: [2, 6]": SHEET.replace("step: {range: [2, 6],", "step: {range: [2, 60000],", 1)}[change]
    with pytest.raises(labs.SheetError) as err:
        labs.parse_sheet(bad, "p_spec.md")
    issues = [i for i in err.value.issues if message in i.message]
    assert issues, err.value.issues
    assert issues[0].field.endswith(field) and issues[0].line == _line_of(change)
