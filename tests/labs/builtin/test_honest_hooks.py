"""The honest-student hooks of the labs this branch owns: each returns an answer that gets full marks."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

import labs

HOOKS = {"loadcell_calibration": ("calibration", "cell", "tap", "natural_frequency"),
         "load_emulation": ("inertia", "backlash"),
         "pid_tuning": ("speed_step", "position_step", "load_step", "derivative_filter"), "nonlinear": ("afc",)}


@pytest.mark.parametrize(("lab", "task"), [(lab, t) for lab, tasks in HOOKS.items() for t in tasks])
def test_the_honest_hook_gets_full_marks(lab, task):
    sheet = labs.builtin_sheet(lab)
    honest = importlib.import_module(f"labs.builtin.{lab}.honest").honest
    for i, name in enumerate(("ada", "bo.chen")):
        # A task with specs hands the student's own, as the audit does (they read them on the task).
        specs = {"specs": labs.task_specs(sheet, sheet.task(task), name)} if sheet.task(task).specs else {}
        answer, recording = honest(task, labs.variant_setup(sheet, name), np.random.default_rng(i), **specs)
        g = labs.grade(sheet, task, name, answer, recording)
        assert g.score == 1.0, (name, [c.feedback for c in g.checks if not c.passed])
