"""Sampling: the longest control period is each student's own — set by their motor's τ/K through the held
first period's kick — a bench sweep measures it within the sheet's 1.5 %, and neither a guess nor a
classmate's answer passes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

import labs
from labs.audit import audit_sheet
from labs.builtin.sampling import graders as G
from labs.builtin.sampling import honest as H
from sim.rigs import RIGS

from ..conftest import STUDENTS, grade

SHEET = labs.builtin_sheet("sampling")
TOLERANCE = 0.015


def _bench(student: str = "ada", **changes: float) -> dict:
    return {**labs.variant_setup(SHEET, student), **{f"rig.motor.{k}": v for k, v in changes.items()}}


def _answer(student: str) -> float:
    return G.longest_period_of(labs.variant_setup(SHEET, student))


def test_the_truth_is_where_the_held_first_period_lands_20_percent_over_the_step():
    """Closed form: the step's first output Kp·0.4 V is held for the whole period (the integral joins from the
    next), so the first sample is K·Kp·0.4·(1 − e^(−(T − L/R)/τ)); at 20 % over, T is the truth."""
    bench = _bench()
    delay_s = bench["rig.motor.inductance_h"] / bench["rig.motor.resistance_ohm"]
    kp = G.PI["controller.pid.kp"]
    for k, tau in ((2.5, 0.8), (1.0, 1.0), (1.5, 2.0), (0.55, 4.0)):
        truth = G.longest_period_of(_bench(gain_rad_s_per_v=k, time_constant_s=tau))
        kick = brentq(lambda t, k=k, tau=tau: k * kp * (1 - math.exp(-(t - delay_s) / tau)) - 1.2, delay_s, 1.0)
        assert truth == pytest.approx(kick, rel=3e-3), (k, tau)


def test_the_overshoot_climbs_steeply_through_the_spec_at_the_truth():
    """What makes it measurable: 1.2 points of overshoot per 1 % of period, so 1.5 % of period is ~2 points."""
    values = RIGS["fractional"].settings.validate({**_bench(), "rig.tach.noise_rad_per_s": 0.0})
    truth = G.longest_period_of(values)
    below, at, above = (G.overshoot_at(values, truth * f) for f in (1 - TOLERANCE, 1.0, 1 + TOLERANCE))
    assert below < 19.0 < at <= 20.0 < 21.0 < above
    assert (above - below) / (2 * TOLERANCE * 100) == pytest.approx(1.2, rel=0.1)


def test_variants_spread_over_a_decade_of_periods():
    periods = [_answer(f"spread-{i}") for i in range(40)]
    # The sheet's τ/K from 0.32 to 7.3: 20 ms to 0.46 s; 40 students reach a factor 6 at least.
    assert min(periods) > 0.019 and max(periods) < 0.47
    assert max(periods) / min(periods) > 6, periods


def test_each_student_is_graded_against_their_own_period():
    periods = {s: _answer(s) for s in STUDENTS}
    a, b = max(periods, key=periods.get), min(periods, key=periods.get)
    assert abs(periods[a] / periods[b] - 1) > 2 * TOLERANCE  # each answer is outside the other's band
    for owner, other in ((a, b), (b, a)):
        own = grade("sampling", "longest_period", owner, {"period_s": periods[owner]})
        assert own.score == 1.0
        borrowed = grade("sampling", "longest_period", other, {"period_s": periods[owner]})
        assert borrowed.score == 0.0 and "Longest period" in borrowed.checks[0].feedback
        assert borrowed.checks[0].target == periods[other]


def test_the_tachometer_channel_resolves_the_step():
    """The sheet's ±0.5 V tachometer range: one code at 10 bits is 0.5 % of the 0.4 rad/s step (±10 V: 10 %)."""
    bench = labs.variant_setup(SHEET, "ada")
    code_rad_s = 2 * bench["rig.daq.tach_range_v"] / 2**10 / bench["rig.tach.gain_v_per_rad_s"]
    assert code_rad_s / G.PI["reference.amplitude"] == pytest.approx(0.0049, rel=0.01)


@pytest.mark.parametrize("student", STUDENTS)
def test_the_honest_sweep_lands_within_half_the_tolerance(student):
    bench = labs.variant_setup(SHEET, student)
    answer, recording = H.honest("longest_period", bench, np.random.default_rng(3))
    assert recording is None
    assert answer["period_s"] == pytest.approx(_answer(student), rel=TOLERANCE / 2)
    assert grade("sampling", "longest_period", student, answer).score == 1.0


def test_the_raw_tachometer_puts_a_fast_motors_period_too_long():
    """A plausible wrong answer: the overshoot read off the tachometer as it is. At a 20 ms period its 7 ms lag
    still holds e^(−20/7) = 6 % of the last sample, so the 20 % peak reads ~14 %, and a period 5 % longer
    still reads under the spec: that student's answer is at least 5 % long, past the 1.5 %."""
    bench = _bench(gain_rad_s_per_v=2.5, time_constant_s=0.8)
    truth = G.longest_period_of(bench)
    assert truth == pytest.approx(0.0205, rel=0.01)
    rng = np.random.default_rng(5)
    assert H.bench_overshoot(bench, truth, rng, 24) == pytest.approx(20.0, abs=1.5)
    assert H.bench_overshoot(bench, truth, rng, 24, undo_lag=False) == pytest.approx(14.0, abs=1.5)
    assert H.bench_overshoot(bench, 1.05 * truth, rng, 24, undo_lag=False) < 20.0
    g = grade("sampling", "longest_period", "ada", {"period_s": 1.05 * _answer("ada")})
    assert g.score == 0.0 and "Longest period" in g.checks[0].feedback


def test_the_longest_period_meets_the_audit_thresholds():
    """Issue 16's thresholds, on 40 students (docs/lab-audit.md has the 100-student figures)."""
    (task,) = audit_sheet(SHEET, variants=40, tasks=["longest_period"]).tasks
    assert task.attempts == 1
    assert task.guess.rate is not None and task.guess.rate <= 0.05, task.guess
    assert task.copy.rate is not None and task.copy.rate <= 0.05, task.copy
    assert task.reference.rate == 1.0
    assert task.honest.rate is not None and task.honest.rate >= 0.99, task.honest


@pytest.mark.parametrize("student", STUDENTS)
def test_the_900_hz_load_appears_folded_in_the_recorded_force(student):
    """Task 2 measured: the brake's 900 Hz load, sampled with its command at the bench's own period, shakes the
    housing at |900 − fs|, and a second of the load cell's force shows it within a tenth of the 1 Hz asked."""
    bench = labs.variant_setup(SHEET, student)
    fs = 1.0 / bench["rig.sample_period_s"]
    seen = H.apparent_ripple_hz(bench, np.random.default_rng(1))
    assert seen == pytest.approx(fs - 900.0, abs=0.1)
    assert grade("sampling", "alias", student, {"alias_hz": seen}).score == 1.0


def test_the_fold_moves_with_the_sampling_rate_and_a_1_khz_answer_fails():
    """At 1 kHz the ripple would sit at 100 Hz for everyone (version 2); each bench's own rate moves it, so the
    1 kHz fold fails with the check's feedback."""
    bench = labs.variant_setup(SHEET, "ada")
    at_1khz = H.apparent_ripple_hz({**bench, "rig.sample_period_s": 1e-3}, np.random.default_rng(2))
    assert at_1khz == pytest.approx(100.0, abs=0.1)
    assert abs(H.apparent_ripple_hz(bench, np.random.default_rng(2)) - at_1khz) > 50.0
    g = grade("sampling", "alias", "ada", {"alias_hz": at_1khz})
    assert g.score == 0.0 and "Apparent frequency" in g.checks[0].feedback
