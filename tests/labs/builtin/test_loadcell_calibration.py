"""The load-cell calibration on dead weights: each student's cell found from their own readings.

The cell reads ``R = V₀/g + (1 + e)·(F ∓ h/2 + 4b·F·(1 − F/F_fs))`` newtons on the nominal scale
(:mod:`sim.loadcell`), F = m·g₀·L/r the weight's force on the cell. The oracles here are that closed form
and the student's variant (their e, V₀, b, h); the tolerances come from the noise: σ 0.02 N a sample, 3000
samples a weight, so a reading's mean is good to 0.4 mN — 10⁻⁵ of full scale.
"""

from __future__ import annotations

import numpy as np
import pytest

import labs
from labs.builtin.loadcell_calibration import graders as G
from labs.builtin.loadcell_calibration import honest as HON
from labs.builtin.loadcell_calibration import reference as R
from labs.builtin.loadcell_calibration import weights as W
from sim.loadcell import STANDARD_GRAVITY_M_S2

from ..conftest import STUDENTS, failed

SHEET = labs.builtin_sheet("loadcell_calibration")
WEIGHT_TASKS = ("calibration", "cell")
#: The cell's model constants on every bench: its lever (m), full scale (N), conditioner (V/N); the arm (m).
LEVER_M, FULL_SCALE_N, V_PER_N, ARM_M = 0.1, 44.5, 0.1, 0.15


def _truth(student: str) -> dict[str, float]:
    v = labs.variant_setup(SHEET, student)
    return {k: float(v[f"rig.loadcell.{k}"]) for k in ("gain_error", "offset_v", "nonlinearity", "hysteresis")}


def _grade(task: str, student: str, answer) -> labs.Grade:
    return labs.grade(SHEET, task, student, answer)


def test_the_readings_are_the_cells_model_up_then_down():
    """Each settled reading is the closed form on its branch, to the mean's noise (5 σ of 0.4 mN)."""
    bench = labs.variant_setup(SHEET, "ada")
    c = _truth("ada")
    r = W.hang(bench, np.random.default_rng(3))
    f = np.array(W.MASSES_KG) * STANDARD_GRAVITY_M_S2 * ARM_M / LEVER_M
    h = c["hysteresis"] * FULL_SCALE_N
    bow = 4 * c["nonlinearity"] * f * (1 - f / FULL_SCALE_N)
    expected = c["offset_v"] / V_PER_N + (1 + c["gain_error"]) * (f + r.branch * h / 2 + bow)
    sigma = 0.02 * (1 + c["gain_error"]) / np.sqrt((W.HOLD_S - W.SETTLE_S) / 1e-4)
    np.testing.assert_allclose(r.force_n, expected, rtol=0, atol=5 * sigma)
    # The untouched cell reads its offset; back at nothing it keeps half its band (the return-to-zero error).
    assert r.force_n[0] == pytest.approx(c["offset_v"] / V_PER_N, abs=5 * sigma)
    assert r.force_n[-1] - r.force_n[0] == pytest.approx((1 + c["gain_error"]) * h / 2, abs=5 * sigma * 2 ** 0.5)


def test_a_sudden_hang_at_half_damping_loses_the_band():
    """Why the sheet sets the damper to critical: at ζ 0.5 each hang overshoots by 16 % of its 7.4 N step, far
    more than the band (at most 0.09 N), and the ring that follows drags the band to and fro; it settles where
    the ring's last big swing left it, not on the branch the load came from. Unloading minus loading then
    reads anywhere from −0.6 to +0.25 of the band (these five variants), while critically damped it is the band."""
    for student in ("ada", "bo.chen", "carmen-7", "d1", "d5"):
        bench = labs.variant_setup(SHEET, student)
        c = _truth(student)
        band = c["hysteresis"] * FULL_SCALE_N * (1 + c["gain_error"])
        for zeta in (0.5, 1.0):
            r = W.hang(bench, np.random.default_rng(0), {**R.QUIET, "rig.loadcell.damping_ratio_with_damper": zeta})
            up, down = r.force_n[1:6], r.force_n[len(W.UP_KG):][::-1][1:]  # 0.5 … 2.5 kg both ways
            seen = float(np.mean(down - up)) / band
            if zeta == 1.0:
                assert seen == pytest.approx(1.0, abs=1e-3), student
            else:
                assert -0.7 < seen < 0.3, (student, seen)


def test_three_kilograms_stay_inside_the_adc_on_the_highest_reading_cell_and_more_clip():
    """5 V at 0.1 V/N is 50 N, 3.4 kg on the arm; the sheet's worst cell (+5 %, +0.15 V, the widest band)
    reads 3 kg at 4.78 V, and clips from 3.14 kg on."""
    corner = {"rig.loadcell.gain_error": 0.05, "rig.loadcell.offset_v": 0.15, "rig.loadcell.hysteresis": 0.002,
              "rig.loadcell.nonlinearity": 0.002}
    bench = labs.variant_setup(SHEET, "ada")
    r = W.hang(bench, np.random.default_rng(0), corner, masses_kg=(0.0, 3.0, 3.3))
    f3 = 3.0 * STANDARD_GRAVITY_M_S2 * ARM_M / LEVER_M
    assert r.force_n[1] * V_PER_N == pytest.approx(1.05 * (f3 - 0.002 * FULL_SCALE_N / 2) * V_PER_N + 0.15
                                                   + 1.05 * 4 * 0.002 * f3 * (1 - f3 / FULL_SCALE_N) * V_PER_N,
                                                   abs=1e-4)
    assert r.force_n[1] * V_PER_N < 4.9
    assert r.force_n[2] * V_PER_N == pytest.approx(5.0, abs=1e-3)  # pinned at the ADC's top code


@pytest.mark.parametrize("student", STUDENTS)
def test_the_reference_finds_the_students_own_cell_and_gets_full_marks(student):
    c = _truth(student)
    ans = R.answer("cell", student)
    # A quiet bench: the fit's only error is the ADC-free rounding, far inside every tolerance.
    assert ans["gain_error_pct"] == pytest.approx(100 * c["gain_error"], abs=1e-6)
    assert ans["offset_v"] == pytest.approx(c["offset_v"], abs=1e-8)
    assert ans["nonlinearity_pct_fs"] == pytest.approx(100 * c["nonlinearity"], abs=1e-6)
    assert ans["hysteresis_pct_fs"] == pytest.approx(100 * c["hysteresis"], abs=1e-6)
    for task in WEIGHT_TASKS:
        g = _grade(task, student, R.answer(task, student))
        assert g.score == 1.0, failed(g)


@pytest.mark.parametrize("student", [*STUDENTS, "dmitri", "eun-ji"])
def test_an_honest_student_on_a_noisy_bench_gets_full_marks(student):
    bench = labs.variant_setup(SHEET, student)
    for i, task in enumerate(WEIGHT_TASKS):
        answer, _ = HON.honest(task, bench, np.random.default_rng([7, i]))
        g = _grade(task, student, answer)
        assert g.score == 1.0, (task, failed(g))


def test_plausible_wrong_answers_get_their_checks_feedback():
    student = "ada"
    ref = R.answer("cell", student)
    values, readings = R._readings_of(student)
    f = W.cell_force_n(values, readings.masses_kg)
    # Hysteresis read as the return-to-zero error: half the band.
    half = {**ref, "hysteresis_pct_fs": ref["hysteresis_pct_fs"] / 2}
    # The bow read against the best straight line through the midpoints, not the terminal line: half of it.
    mid = (readings.force_n[1:6] + readings.force_n[len(W.UP_KG):][::-1][1:]) / 2
    line = np.polyval(np.polyfit(f[1:6], mid, 1), f[1:6])
    best_line = {**ref, "nonlinearity_pct_fs": float(np.max(np.abs(mid - line))) / FULL_SCALE_N * 100}
    # The offset in the display's newtons, not the conditioner's volts: ten times too big.
    newtons = {**ref, "offset_v": ref["offset_v"] / V_PER_N}
    for answer, label in ((half, "Hysteresis"), (best_line, "Nonlinearity"), (newtons, "Offset")):
        g = _grade("cell", student, answer)
        wrong = failed(g)
        assert g.score < 1.0 and len(wrong) == 1 and wrong[0].startswith(label) and "asked" in wrong[0], wrong
    # The display's oz·in per count from the inverse factor (7.06 mN·m an oz·in, taken as oz·in per N·m).
    cal = R.answer("calibration", student)
    g = _grade("calibration", student, {**cal, "oz_in_per_count": cal["gain_nm_per_count"] * 7.0616})
    assert [c.name for c in g.checks if not c.passed] == ["oz-in"] and g.score == 0.8
    # The line forced through zero counts: the cell's offset (up to 0.15 V, 3 % of the span) left in.
    g = _grade("calibration", "bo.chen", {**R.answer("calibration", "bo.chen"), "offset_counts": 0.0})
    assert any("Calibration error" in t and "asked" in t for t in failed(g)), failed(g)


def test_the_calibration_is_judged_over_the_weights_range_against_the_true_sensor():
    """The metric's oracle: a line exactly through the true midway counts at 0 and 4.413 N·m is off only by the
    bow, whose worst distance from its chord is at half span, b·F_fs·(span/F_fs)²… here computed directly."""
    ctx = labs.metrics.Context(labs.variant_setup(SHEET, "ada"))
    lo, hi = G.true_counts(ctx, np.array([0.0, 4.413]))
    gain = 4.413 / (hi - lo)
    err = G.calibration_error_pct_fs(labs.metrics.Context(ctx.setup, answer={
        "gain_nm_per_count": gain, "offset_counts": lo}), high_nm=4.413)
    torque = np.linspace(0, 4.413, 81)
    chord = (G.true_counts(ctx, torque) - lo) * gain
    assert err == pytest.approx(np.max(np.abs(chord - torque)) / 4.413 * 100, rel=1e-9)
    assert 0 < err < 0.25  # the bow alone: at most 0.2 % of full scale
