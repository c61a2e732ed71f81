"""Sampling: the longest control period is each student's own — set by their motor's K and τ — and each
student is graded against their own answer, not a class-wide one."""

from __future__ import annotations

import labs
from labs.builtin.sampling import graders as G

from ..conftest import STUDENTS, grade


def _answer(student: str) -> float:
    return G.longest_period_of(labs.variant_setup(labs.builtin_sheet("sampling"), student))


def test_variants_have_measurably_different_longest_periods():
    periods = {s: _answer(s) for s in STUDENTS}
    # "Measurably": the spread is far wider than the 15 % the check tolerates.
    assert max(periods.values()) / min(periods.values()) > 1.5, periods


def test_each_student_is_graded_against_their_own_period():
    periods = {s: _answer(s) for s in STUDENTS}
    a, b = max(periods, key=periods.get), min(periods, key=periods.get)
    assert abs(periods[a] / periods[b] - 1) > 0.35  # each answer is outside the other's tolerance band
    for owner, other in ((a, b), (b, a)):
        own = grade("sampling", "longest_period", owner, {"period_s": periods[owner]})
        assert own.score == 1.0
        borrowed = grade("sampling", "longest_period", other, {"period_s": periods[owner]})
        assert borrowed.score == 0.0 and "Longest period" in borrowed.checks[0].feedback
        assert borrowed.checks[0].target == periods[other]


def test_the_period_grows_with_the_motor_time_constant_and_shrinks_with_its_gain():
    """The physics behind the spread: a slower plant tolerates a longer period, a stiffer loop a shorter one."""
    base = labs.variant_setup(labs.builtin_sheet("sampling"), "ada")

    def longest(k: float, tau: float) -> float:
        return G.longest_period_of({**base, "rig.motor.gain_rad_s_per_v": k, "rig.motor.time_constant_s": tau})

    slow, fast = longest(1.5, 1.8), longest(1.5, 0.6)
    weak, strong = longest(1.2, 1.0), longest(1.9, 1.0)
    assert slow > 1.5 * fast and weak > 1.2 * strong
