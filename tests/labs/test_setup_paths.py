"""What a setup task lets a student set has one definition: the form the page builds from the task's JSON Schema
offers exactly the settings the parser accepts, and none it refuses."""

from __future__ import annotations

import pytest

import labs
from labs.builtin import LABS
from labs.submissions import parse_setup
from labs.variants import variant_setup
from sim.rigs import RIGS

SETUP_TASKS = [(lab, t.id) for lab in LABS for t in labs.builtin_sheet(lab).tasks if t.kind == "setup"]


@pytest.mark.parametrize("lab,task_id", SETUP_TASKS)
def test_the_schema_offers_exactly_what_the_parser_accepts(lab, task_id):
    sheet = labs.builtin_sheet(lab)
    task = sheet.task(task_id)
    offered = labs.submission_schema(sheet, task_id)["properties"]["setup"]["properties"]
    assert offered, "a setup task offers something to set"
    assert list(offered) == list(sheet.settable_paths(task))
    bench = variant_setup(sheet, "ada")
    for path in offered:  # each alone, at the value the student's bench has: accepted
        parse_setup(sheet, task, {"setup": {path: bench[path]}}, bench)
    for setting in RIGS[sheet.rig].settings:
        if setting.path in offered:
            continue
        with pytest.raises(labs.SubmissionFormatError) as err:
            parse_setup(sheet, task, {"setup": {setting.path: bench[setting.path]}}, bench)
        assert err.value.field == f"setup.{setting.path}"


def test_a_randomised_setting_is_the_students_own_to_measure_never_to_set():
    sheet = labs.builtin_sheet("pid_tuning")
    task = next(t for t in sheet.tasks if t.kind == "setup")
    randomised = sheet.hidden_paths()
    assert randomised and randomised <= sheet.locked_paths() <= sheet.task_locked_paths(task)
    assert not randomised & set(sheet.settable_paths(task))
