"""Lab sheets: every error is reported, each with its file, line and field; the CLI prints them one a line."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

import labs
from app.cli import main

GOOD = textwrap.dedent("""\
    ---
    id: tiny
    title: A tiny lab
    version: 1
    rig: fractional
    seed: 5
    fixes:
      rig.sample_period_s: 0.001
    randomise:
      rig.motor.gain_rad_s_per_v: {relative: 0.1}
    tasks:
      - id: k
        title: Your K
        points: 2
        submit:
          answer: {K: {type: number, unit: (rad/s)/V}}
        checks:
          - {name: K, metric: answer, args: {field: K}, target: {truth: motor_gain}, tolerance: 5%, points: 2}
    ---
    # Body
    """)

BROKEN = textwrap.dedent("""\
    ---
    id: Bad Id
    title: A broken lab
    version: 1
    rig: fractional
    seed: 5
    fixes:
      rig.sample_period_s: 7.0
      rig.motor.no_such_thing: 1
    randomise:
      rig.motor.gain_rad_s_per_v: {range: [0.5, 500]}
    tasks:
      - id: k
        title: Your K
        points: 3
        feedback: sometimes
        submit:
          answer: {K: {type: number}}
        checks:
          - {name: K, metric: no_such_metric, target: 1, tolerance: 0.1, points: 2}
    ---
    """)


def test_a_good_sheet_loads_with_its_fixes_and_ranges(tmp_path):
    path = tmp_path / "tiny.md"
    path.write_text(GOOD)
    sheet = labs.load_sheet(path)
    assert sheet.fixed == {"rig.sample_period_s": 0.001}
    (r,) = sheet.randomise
    # ±10 % of the declared default 1.52 (rad/s)/V.
    assert (r.low, r.high) == pytest.approx((1.368, 1.672))
    assert sheet.task("k").fields[0].unit == "(rad/s)/V"


def test_a_code_task_has_a_cooldown_unless_its_sheet_says_otherwise():
    """Issue 20: a student's controller holds a grading worker the class shares, so a code task without a
    ``cooldown_s`` gets 30 s between attempts; a sheet's own value (0 too) stands, other tasks keep none."""
    sheet = labs.builtin_sheet("pid_tuning")
    assert sheet.task("speed_code").kind == "code" and sheet.task("speed_code").cooldown_s == 30.0
    assert sheet.task("position_step").cooldown_s == 0.0
    source = Path(sheet.file).read_text(encoding="utf-8").replace("  - id: speed_code\n",
                                                                  "  - id: speed_code\n    cooldown_s: 0\n")
    assert labs.parse_sheet(source).task("speed_code").cooldown_s == 0.0


def test_every_error_of_a_broken_sheet_has_its_file_line_and_field(tmp_path):
    path = tmp_path / "broken.md"
    path.write_text(BROKEN)
    issues = labs.validate_sheet(path)
    found = {(i.line, i.field) for i in issues}
    assert all(i.file == str(path) for i in issues)
    assert (2, "id") in found
    assert (8, "fixes.rig.sample_period_s") in found
    assert (9, "fixes.rig.motor.no_such_thing") in found
    assert (11, "randomise.rig.motor.gain_rad_s_per_v.range") in found
    assert (15, "tasks[0].points") in found  # the checks add up to 2, not 3
    assert (16, "tasks[0].feedback") in found
    assert (20, "tasks[0].checks[0].metric") in found
    period = next(i for i in issues if i.field == "fixes.rig.sample_period_s")
    assert "0.5" in period.message  # the setting's own valid range, from its declaration


def test_a_sheet_that_is_not_yaml_points_at_the_line(tmp_path):
    path = tmp_path / "bad.md"
    path.write_text("---\nid: x\ntitle: [unclosed\n---\n")
    (issue,) = labs.validate_sheet(path)
    assert issue.line in (3, 4) and "YAML" in issue.message


def test_cli_validate_prints_one_error_a_line_and_exits_1(tmp_path, capsys):
    path = tmp_path / "broken.md"
    path.write_text(BROKEN)
    assert main(["lab", "validate", str(path)]) == 1
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == len(labs.validate_sheet(path)) >= 7
    assert lines[0].startswith(f"{path}:2: id: ")


def test_cli_validate_accepts_every_builtin_sheet(capsys):
    # Validation is the point here; the audit validate adds (its warnings) is tested in test_audit.py, so it
    # draws the fewest variants it takes.
    for sheet in labs.builtin_sheets():
        assert main(["lab", "validate", sheet.file, "--variants", "2"]) == 0
    assert len(labs.builtin_sheets()) == 6
