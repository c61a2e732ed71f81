"""The lab audit: its strategy is the best cover, its computed guess rate is what graded guessers get, and
every built-in task's figures are measured (at N = 100 for the tasks that do not run the rig).

The audit's arithmetic is tested on sheets written here (``MOTOR_SHEET``, ``FIXED_RATE_SHEET``), so its
closed-form oracles do not move when the built-in labs are retuned; only the tests whose point is the
built-ins themselves audit those."""

from __future__ import annotations

import dataclasses
import json
import math
from itertools import combinations
from pathlib import Path

import numpy as np
import pytest

import labs
from app.cli import main
from labs.audit import SheetAudit, audit_sheet, students
from labs.audit_cover import best_points, covered, field_intervals
from labs.audit_doc import markdown, table
from labs.builtin import LABS
from labs.metrics import Context
from labs.sheet import AuditThresholds

#: Students per figure for answer and recording tasks, as the issue asks.
N = 100
#: Setup and code tasks run the rig for every variant and every guess (a 100 s repetitive-control run is
#: 11 s for 100 variants): the suite audits them on this many, benchmarks/lab_audit.py on more.
N_RUN = 3

#: system_id version 1 (before issue 16's retune): K ±10 % accepted within 3 %, τ ±15 % within 5 %, each
#: check's verdict told, five attempts — the closed-form shares of one guess are 32.0 % and 36.5 %.
MOTOR_SHEET = """---
id: motor_audit
title: K and τ, each its own check
version: 1
rig: fractional
seed: 6006
fixes:
  rig.sample_period_s: 0.001
  controller.kind: open_loop
randomise:
  rig.motor.gain_rad_s_per_v: {relative: 0.1}
  rig.motor.time_constant_s: {relative: 0.15}
tasks:
  - id: motor
    title: K and τ of your motor from a voltage step
    points: 10
    attempts: 5
    feedback: immediately
    submit:
      answer:
        K: {type: number, unit: (rad/s)/V, label: Motor gain K}
        tau: {type: number, unit: s, label: Time constant τ}
    checks:
      - {name: K, metric: answer_relative_error_pct, args: {field: K, truth: motor_gain}, at_most: 3, points: 5,
         label: Error in K}
      - {name: tau, metric: answer_relative_error_pct, args: {field: tau, truth: motor_time_constant}, at_most: 5,
         points: 5, label: Error in τ}
---
# K and τ

Step the amplifier's voltage and identify your motor's velocity plant `K/(τs + 1)`.
"""

#: sampling version 2's alias and ADC tasks: at a fixed 1 kHz the 900 Hz ripple always lands at 100 Hz
#: (a blind guesser passes 100 %); one ADC code takes one of three values (the bits), unlimited attempts.
FIXED_RATE_SHEET = """---
id: fixed_rate
title: Sampling at a fixed 1 kHz
version: 1
rig: fractional
seed: 3003
fixes:
  rig.sample_period_s: 0.001
  rig.velocity_window: 4
randomise:
  rig.daq.bits: {choices: [10, 12, 14]}
tasks:
  - id: alias
    title: Where a 900 Hz ripple appears at 1 kHz
    points: 5
    submit:
      answer: {alias_hz: {type: number, unit: Hz}}
    checks:
      - {name: alias, metric: answer, args: {field: alias_hz}, target: {truth: alias_frequency}, tolerance: 1,
         unit: Hz, label: Apparent frequency, points: 5}
  - id: adc_bits
    title: One code of the load-cell ADC, in N·m
    points: 5
    submit:
      answer: {lsb_nm: {type: number, unit: N·m}}
    checks:
      - {name: lsb, metric: answer, args: {field: lsb_nm}, target: {truth: loadcell_torque_lsb}, tolerance: 2%,
         unit: N·m, label: Torque per code, points: 5}
---
# Sampling at a fixed 1 kHz

1. A 900 Hz tachometer ripple is sampled at 1 kHz. At what frequency does it appear in your recording?
2. Your DAQ's bits are on your bench. What torque is one code of the load-cell channel worth?
"""


def _sheet(text: str, **task_changes: object) -> labs.LabSheet:
    """A sheet of this file, as an instructor's upload (no reference or honest module), its tasks changed."""
    sheet = labs.parse_sheet(text, "upload.md")
    return dataclasses.replace(sheet, tasks=tuple(dataclasses.replace(t, **task_changes) for t in sheet.tasks))


@pytest.fixture(scope="module")
def audits() -> dict[str, SheetAudit]:
    return {lab: audit_sheet(labs.builtin_sheet(lab), variants=N, run_variants=N_RUN) for lab in LABS}


def _sigma(p: float, n: int) -> float:
    return math.sqrt(max(p * (1 - p), 1.0 / n) / n)


def test_the_best_values_cover_as_many_variants_as_any_choice_does():
    rng = np.random.default_rng(7)
    for trial in range(30):
        centre = rng.uniform(1.0, 2.0, 12)
        half = centre * rng.uniform(0.02, 0.1, 12)
        lo, hi = centre - half, centre + half
        for k in (1, 2, 3):
            got = covered(lo, hi, best_points(lo, hi, k)).sum()
            # Brute force over every set of k right ends (some best set is made of them).
            best = max(covered(lo, hi, list(c)).sum() for c in combinations(hi, k))
            assert got == best, (trial, k)


def test_attempts_beyond_the_sampled_variants_sweep_the_gaps():
    lo, hi = np.array([1.0, 3.0]), np.array([1.1, 3.1])
    points = best_points(lo, hi, 5)
    assert len(points) == 5 and covered(lo, hi, points).all()
    assert all(1.0 <= p <= 3.1 for p in points)


def test_one_guess_covers_the_closed_form_share_of_each_motor_parameter():
    """K is uniform on K0 ± 10 % and accepted within 3 %: a guess x passes for a true K in [x/1.03, x/0.97],
    and the best x puts that top at 1.1 K0, covering 1.1 (1 − 0.97/1.03) / 0.2 = 32.0 % of the range.
    τ (± 15 %, 5 %): 1.15 (1 − 0.95/1.05) / 0.3 = 36.5 %. The value is learnt from 1000 variants' truths and
    its share measured on 1000 others."""
    sheet = _sheet(MOTOR_SHEET)
    task = sheet.task("motor")
    plan, test = (field_intervals(task, [Context(labs.variant_setup(sheet, s)) for s in students(who, 1000, 0)])
                  for who in ("plan", "audit"))
    assert plan is not None and test is not None
    expected = {"K": 1.1 * (1 - 0.97 / 1.03) / 0.2, "tau": 1.15 * (1 - 0.95 / 1.05) / 0.3}
    for p, t in zip(plan, test, strict=True):
        share = covered(t.lo, t.hi, best_points(p.lo, p.hi, 1)).mean()
        assert abs(share - expected[p.field]) <= 3 * _sigma(expected[p.field], 1000), (p.field, share)


def test_every_builtin_task_has_its_figures(audits):
    for lab, audit in audits.items():
        assert [t.task for t in audit.tasks] == [t.id for t in labs.builtin_sheet(lab).tasks]
        for t in audit.tasks:
            n = N if t.kind in ("answer", "recording") else N_RUN
            for name in ("guess", "copy", "reference"):
                fig = getattr(t, name)
                assert fig.rate is not None and 0.0 <= fig.rate <= 1.0 and fig.n == n, (lab, t.task, name, fig)
            assert t.honest.rate is not None or "no honest model" in t.honest.note, (lab, t.task)


def test_the_computed_guess_rate_is_what_graded_guessers_get(audits):
    """Two independent estimates of one chance — the strategy's cover of one set of variants' truths, and
    guessers graded by the engine on another set, reading only what the student is shown — agree within
    three standard errors of their difference."""
    checked = 0
    for lab, audit in audits.items():
        for t in audit.tasks:
            if t.kind != "answer":
                continue
            g = t.guess
            assert g.simulated is not None and g.simulated_n == g.n == N, (lab, t.task)
            p = (g.rate + g.simulated) / 2
            assert abs(g.rate - g.simulated) <= 3 * math.sqrt(2) * _sigma(p, N), (lab, t.task, g)
            checked += 1
    assert checked == 9


def test_the_honest_students_of_system_id_and_sampling_are_measured(audits):
    for lab in ("system_id", "sampling"):
        for t in audits[lab].tasks:
            assert t.honest.rate is not None and t.honest.n == N, (lab, t.task, t.honest)


def test_the_dead_weight_tasks_of_loadcell_calibration_meet_the_thresholds(audits):
    """Issue 17's rebuilt tasks: the calibration line (a custom metric, so guessed from classmates' answers)
    and the cell's four numbers (each field's interval), at N = 100."""
    tasks = {t.task: t for t in audits["loadcell_calibration"].tasks}
    for name in ("calibration", "cell"):
        t = tasks[name]
        assert t.past() == [] and t.honest.n == N, (name, t.warnings())
        assert t.reference.rate == 1.0 and (t.honest.rate or 0.0) >= 0.99, name
        assert (t.guess.rate or 0.0) <= 0.05 and (t.guess.simulated or 0.0) <= 0.05 and (t.copy.rate or 0.0) <= 0.05


def test_a_scripted_blind_guesser_passes_a_motor_task_no_more_than_the_audit_says():
    """A guesser who read the sheet (K ±10 %, τ ±15 % around the rig's defaults) sweeps each in steps of the
    tolerance's width and keeps a value once its check passes — written here, not by the audit's code."""
    sheet = _sheet(MOTOR_SHEET)
    task = sheet.task("motor")
    k0, tau0 = 1.52, 1.01  # the rig's defaults (the sheet randomises around them)
    ks = k0 * np.array([1.0, 0.94, 1.06, 0.88, 1.12])
    taus = tau0 * np.array([1.0, 0.9, 1.1, 0.8, 1.2])
    passed = 0
    for i in range(50):
        student = f"scripted-{i}"
        ki = ti = 0
        for _ in range(task.attempts):
            g = labs.grade(sheet, "motor", student, {"K": float(ks[ki]), "tau": float(taus[ti])})
            seen = labs.visible(g.to_json(), task, past_deadline=False)
            if seen["score"] == 1.0:
                passed += 1
                break
            ok = {c["name"]: c["passed"] for c in seen["checks"]}
            ki += 0 if ok["K"] else 1
            ti += 0 if ok["tau"] else 1
    rate = audit_sheet(sheet, variants=N).tasks[0].guess.rate
    assert rate is not None
    margin = 3 * _sigma(rate, 50) + 1 / 50
    assert passed / 50 <= rate + margin, (passed, rate)


def test_the_builtin_labs_meet_their_thresholds(audits):
    """Answer and recording tasks at N = 100, every figure. Setup and code tasks run the rig per variant (the
    nonlinear lab's six tasks at 40 are 8 min of one core), so the suite holds their reference and honest
    students to 100 % on its three; their guess and copy at 40 are in docs/lab-audit.md, checked below."""
    for lab, audit in audits.items():
        for t in audit.tasks:
            if t.kind in ("answer", "recording"):
                assert t.past() == [], (lab, t.task, t.warnings())
            else:
                assert t.reference.rate == 1.0 and t.honest.rate == 1.0, (lab, t.task, t.reference, t.honest)


def test_the_audit_in_the_docs_is_of_these_sheets_and_within_every_threshold():
    """docs/lab-audit.md (``python -m labs.audit_doc --run-variants 40``) names each sheet's hash: a sheet
    changed since is an error here until the table is measured again, and no figure is past its threshold."""
    doc = (Path(__file__).resolve().parents[2] / "docs" / "lab-audit.md").read_text(encoding="utf-8")
    for sheet in labs.builtin_sheets():
        section = doc.split(f"### {sheet.id}\n", 1)[1].split("###", 1)[0]
        assert f"Sheet `{sheet.sha256[:12]}`" in section, f"{sheet.id}: docs/lab-audit.md is of another sheet"
        rows = [line for line in section.splitlines() if line.startswith("| ") and not line.startswith("| task")]
        assert len(rows) == len(sheet.tasks)
        assert all(row.rstrip().endswith("| none |") for row in rows), (sheet.id, rows)


def test_an_uploaded_sheet_is_audited_from_its_truths_and_says_what_it_cannot_compute():
    audit = audit_sheet(_sheet(MOTOR_SHEET), variants=40)
    motor = audit.tasks[0]
    assert motor.guess.rate is not None and motor.copy.rate is not None
    assert "exact answer" in motor.copy.note
    assert motor.reference.rate is None and "no reference" in motor.reference.note
    assert motor.honest.rate is None and motor.honest.note == "no honest model"


def test_a_guesser_told_nothing_until_the_deadline_passes_less_often():
    """Per-check verdicts let a guesser search K and τ apart (5 tries each); with nothing told, five whole
    answers must each land both at once."""
    told = audit_sheet(_sheet(MOTOR_SHEET), variants=N).tasks[0].guess
    blind = audit_sheet(_sheet(MOTOR_SHEET, feedback="after_deadline"), variants=N).tasks[0].guess
    assert "nothing told" in blind.note and "verdict told" in told.note
    assert blind.rate < told.rate
    assert abs(blind.rate - blind.simulated) <= 3 * math.sqrt(2) * _sigma(blind.rate, N)


def test_thresholds_come_from_the_sheet_and_a_task_overrides_them():
    sheet = _sheet(FIXED_RATE_SHEET)
    lenient = dataclasses.replace(sheet, audit=AuditThresholds(guess_max=1.0, copy_max=1.0, honest_min=0.0))
    strict_alias = dataclasses.replace(lenient, tasks=tuple(
        dataclasses.replace(t, audit=AuditThresholds(guess_max=0.0)) if t.id == "alias" else t for t in sheet.tasks))
    audit = audit_sheet(strict_alias, variants=10, tasks=["alias", "adc_bits"])
    alias, adc = audit.tasks
    assert not adc.warnings()
    assert any("blind guesser passes 100%" in w for w in alias.warnings())


def test_the_cli_prints_a_table_or_json_and_validate_warns_but_passes(capsys, tmp_path):
    path = str(tmp_path / "fixed_rate.md")
    Path(path).write_text(FIXED_RATE_SHEET, encoding="utf-8")
    assert main(["lab", "audit", path, "--variants", "10", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["variants"] == 10 and [t["task"] for t in doc["tasks"]] == ["alias", "adc_bits"]
    assert main(["lab", "audit", path, "--variants", "10"]) == 0
    assert "fixed_rate — audit on 10 variants" in capsys.readouterr().out
    assert main(["lab", "validate", path, "--variants", "10"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[-1] == f"{path}: ok"
    assert any("warning: fixed_rate/alias: a blind guesser passes 100%" in line for line in out)


def test_the_table_and_markdown_hold_every_task(audits):
    audit = audits["system_id"]
    text, md = table(audit), markdown(audit)
    for t in audit.tasks:
        assert t.task in text and f"| {t.task} |" in md


def test_the_docs_hold_the_audit_row_of_every_builtin_task():
    """docs/lab-audit.md is written by `python -m labs.audit_doc`; a task added without rerunning it fails here."""
    doc = (Path(__file__).resolve().parents[2] / "docs" / "lab-audit.md").read_text(encoding="utf-8")
    for sheet in labs.builtin_sheets():
        section = doc.split(f"### {sheet.id}\n", 1)[1].split("###", 1)[0]
        for task in sheet.tasks:
            assert f"\n| {task.id} | {task.kind} |" in section, (sheet.id, task.id)
    assert "Measured at N = " in doc
