"""Shared helpers for the labs' tests: grading a built-in lab's answers on several students."""

from __future__ import annotations

import pytest

import labs

#: Several students, so a reference answer is shown to hold across variants, not on one lucky draw.
STUDENTS = ("ada", "bo.chen", "carmen-7")


def grade(lab: str, task: str, student: str, answer, recording=None) -> labs.Grade:
    return labs.grade(labs.builtin_sheet(lab), task, student, answer, recording)


def failed(g: labs.Grade) -> list[str]:
    return [c.feedback for c in g.checks if not c.passed]


@pytest.fixture(params=STUDENTS)
def student(request) -> str:
    return request.param
