"""The grading engine: deterministic, hidden scenarios count, provenance recorded."""

from __future__ import annotations

import labs

from .conftest import grade


def test_regrading_gives_the_same_document():
    answer = {"setup": {"controller": {"pid": {"kp": 2.0, "ki": 20.0, "kd": 0.0}}}}
    first = grade("pid_tuning", "speed_step", "ada", answer).to_json()
    assert grade("pid_tuning", "speed_step", "ada", answer).to_json() == first
    assert first["provenance"]["sheet"] == "pid_tuning" and first["provenance"]["code_version"]
    assert set(first["provenance"]["variant"]["rig"]["motor"]) == {"gain_rad_s_per_v", "time_constant_s"}


def test_hidden_scenarios_are_graded_and_named():
    g = grade("pid_tuning", "speed_step", "ada", {"setup": {"controller": {"pid": {"kp": 2.0, "ki": 20.0}}}})
    hidden = [c for c in g.checks if "hidden" in c.scenario]
    assert hidden and sum(c.max_points for c in hidden) > 0
    assert len(g.plots) == len(labs.builtin_sheet("pid_tuning").task("speed_step").run.scenarios) == 8
    assert g.plots[0].envelope["upper"]


def test_variants_differ_between_students_and_are_stable():
    sheet = labs.builtin_sheet("pid_tuning")
    assert labs.draw_variant(sheet, "ada") == labs.draw_variant(sheet, "ada")
    assert labs.draw_variant(sheet, "ada") != labs.draw_variant(sheet, "bo.chen")
