"""An instructor's sheet with mistakes across keys: every rule the model lists is reported at its line and field,
and the audit thresholds the audit reads are a sheet's keys like any other."""

from __future__ import annotations

import textwrap

import pytest

import labs
from labs.schema import SHEET, TASK
from labs.schema_types import Key, Model, Sub

TANGLED = textwrap.dedent("""\
    ---
    id: tangled
    title: Mistakes between keys
    version: 1
    rig: fractional
    seed: 5
    fixes:
      rig.motor.gain_rad_s_per_v: 1.5
    randomise:
      rig.motor.gain_rad_s_per_v: {relative: 0.1}
    tasks:
      - id: k
        title: Your K
        points: 4
        submit:
          answer: {K: {type: number}}
        checks:
          - {name: K, metric: answer, args: {field: K, scale: 2}, target: {truth: motor_gain}, tolerance: 5%,
             points: 2}
          - {name: tau, metric: answer_relative_error_pct, args: {field: tau, truth: no_such_truth}, at_most: 5,
             points: 1}
      - id: step
        title: A step
        points: 1
        submit:
          setup: {allowed: [controller.pid]}
        run:
          duration_s: 1.0
          base: {controller.pid.kp: -3}
          scenarios:
            - {name: only, hidden: true}
        checks:
          - {name: o, metric: overshoot_pct, at_most: 10, points: 1, scenarios: [missing]}
    ---
    """)


def test_mistakes_between_keys_are_each_reported_at_their_line_and_field():
    with pytest.raises(labs.SheetError) as err:
        labs.parse_sheet(TANGLED, "tangled.md")
    found = {(i.line, i.field): i.message for i in err.value.issues}
    assert all(i.file == "tangled.md" for i in err.value.issues)
    assert "fixed or randomised" in found[(10, "randomise.rig.motor.gain_rad_s_per_v")]
    assert "add up to 3, not 4" in found[(14, "tasks[0].points")]
    assert "scale" in found[(18, "tasks[0].checks[0].args")]  # not a keyword of the metric
    assert "'tau' is not an answer field" in found[(20, "tasks[0].checks[1].args.field")]
    assert "unknown truth" in found[(20, "tasks[0].checks[1].args.truth")]
    assert "[0, 1000]" in found[(29, "tasks[1].run.base.controller.pid.kp")]  # the setting's own range
    assert "visible" in found[(30, "tasks[1].run.scenarios")]
    assert "no scenario named 'missing'" in found[(33, "tasks[1].checks[0].scenarios")]


AUDITED = textwrap.dedent("""\
    ---
    id: audited
    title: Thresholds for the audit
    version: 1
    rig: fractional
    seed: 5
    audit: {guess_max: 0.1, honest_min: 0.95}
    tasks:
      - id: k
        title: Your K
        points: 2
        audit: {copy_max: 0.02}
        submit:
          answer: {K: {type: number}}
        checks:
          - {name: K, metric: answer, args: {field: K}, target: {truth: motor_gain}, tolerance: 5%, points: 2}
      - id: j
        title: Your K again
        points: 2
        submit:
          answer: {K: {type: number}}
        checks:
          - {name: K, metric: answer, args: {field: K}, target: {truth: motor_gain}, tolerance: 5%, points: 2}
    ---
    """)


def test_audit_thresholds_default_and_a_task_inherits_what_it_leaves_out():
    sheet = labs.parse_sheet(AUDITED)
    assert sheet.audit == labs.AuditThresholds(guess_max=0.1, copy_max=0.05, reference_min=1.0, honest_min=0.95)
    own = sheet.task("k").audit
    assert own == labs.AuditThresholds(guess_max=0.1, copy_max=0.02, reference_min=1.0, honest_min=0.95)
    assert sheet.task("j").audit is None and sheet.audit_of(sheet.task("j")) == sheet.audit
    plain = labs.builtin_sheet("system_id")
    assert plain.audit == labs.AuditThresholds(0.05, 0.05, 1.0, 0.99)


def test_malformed_audit_thresholds_are_errors_at_their_line():
    bad = AUDITED.replace("audit: {guess_max: 0.1, honest_min: 0.95}",
                          "audit:\n  guess_max: 1.5\n  copy_max: lots\n  typo_max: 0.1") \
                 .replace("audit: {copy_max: 0.02}", "audit: {reference_min: -0.1}")
    with pytest.raises(labs.SheetError) as err:
        labs.parse_sheet(bad, "audited.md")
    found = {(i.line, i.field): i.message for i in err.value.issues}
    assert found[(8, "audit.guess_max")] == "must be a fraction in [0, 1]"
    assert "must be a number" in found[(9, "audit.copy_max")]
    assert "unknown field" in found[(10, "audit.typo_max")]
    assert found[(15, "tasks[0].audit.reference_min")] == "must be a fraction in [0, 1]"


def _models(model: Model, seen: list[Model]) -> list[Model]:
    if model not in seen:
        seen.append(model)
        for k in model.keys:
            for sub in k.type.models():
                _models(sub, seen)
    return seen


def test_each_key_is_declared_once_with_its_meaning():
    models = _models(SHEET, [])
    assert TASK in models and len(models) >= 10
    for m in models:
        names = [k.name for k in m.keys]
        assert len(names) == len(set(names)), m.name
        assert all(isinstance(k, Key) and k.doc for k in m.keys), m.name
        assert all(rule.__doc__ for rule in m.rules), m.name
    # The task audit is the sheet's audit model again, only inheriting: one declaration of its keys.
    task_audit, sheet_audit = TASK.key("audit").type, SHEET.key("audit").type
    assert isinstance(task_audit, Sub) and isinstance(sheet_audit, Sub)
    assert [k.type for k in task_audit.model.keys] == [k.type for k in sheet_audit.model.keys]
