"""The triad for every task of every built-in lab: the reference answer gets full marks on several
students' variants; a plausible wrong answer gets the specific feedback; a malformed one is a format error."""

from __future__ import annotations

import importlib

import pytest

import labs
from labs.builtin import LABS

from ..conftest import STUDENTS, failed, grade

TASKS = [(lab, t.id) for lab in LABS for t in labs.builtin_sheet(lab).tasks]


def reference(lab: str):
    return importlib.import_module(f"labs.builtin.{lab}.reference")


def recording_for(lab: str, task: str, student: str):
    fn = getattr(reference(lab), "recording", None)
    return fn(task, student) if fn else None


@pytest.mark.parametrize(("lab", "task"), TASKS)
@pytest.mark.parametrize("student", STUDENTS)
def test_reference_answer_gets_full_marks(lab, task, student):
    g = grade(lab, task, student, reference(lab).answer(task, student), recording_for(lab, task, student))
    assert g.score == 1.0, failed(g)
    assert g.points == g.max_points == labs.builtin_sheet(lab).task(task).points


def _pid(**gains):
    return {"setup": {"controller": {"pid": gains}}}


def _scaled(task: str, student: str, **factors: float) -> dict:
    """The student's reference gains for ``task`` with some of them multiplied by a factor."""
    pid = reference("pid_tuning").answer(task, student)["setup"]["controller"]["pid"]
    return _pid(**{k: v * factors.get(k, 1.0) for k, v in pid.items()})


#: (lab, task) → (a plausible wrong answer built from the reference, a phrase its feedback must hold).
WRONG = {
    # The student's own design with twice its Ki: more overshoot than their spec.
    ("pid_tuning", "speed_step"): (lambda s: _scaled("speed_step", s, ki=2.0), "Overshoot"),
    # Half the derivative: a position step that rings past its overshoot.
    ("pid_tuning", "position_step"): (lambda s: _scaled("position_step", s, kd=0.5), "Overshoot"),
    # Half the integral gain: the shaft falls twice as far behind (lost angle = load/Ki).
    ("pid_tuning", "load_step"): (lambda s: _scaled("load_step", s, ki=0.5), "Angle lost"),
    # The filter opened to 10⁴ rad/s: the derivative of the tachometer's noise reaches the DAC.
    ("pid_tuning", "derivative_filter"): (lambda s: _scaled("derivative_filter", s, derivative_filter_rad_s=100.0),
                                          "Sample-to-sample change"),
    ("system_id", "motor"): (lambda s: {"K": 1.3 * labs.variant_setup(labs.builtin_sheet("system_id"), s)[
        "rig.motor.gain_rad_s_per_v"], "tau": labs.variant_setup(labs.builtin_sheet("system_id"), s)[
        "rig.motor.time_constant_s"]}, "K within 3 % and τ within 5 %"),
    ("system_id", "brake"): (lambda s: {"k_brake": 1.0}, "Brake torque constant"),
    # The overshoot read off the tachometer without undoing its lag: the crossing lands ~5 % long.
    ("sampling", "longest_period"): (lambda s: {"period_s": 1.05 * reference("sampling").answer(
        "longest_period", s)["period_s"]}, "Longest period"),
    ("sampling", "alias"): (lambda s: {"alias_hz": 900.0}, "Apparent frequency 900 Hz"),
    ("sampling", "encoder_velocity"): (lambda s: {"resolution_rad_s": 2 * 3.14159 / 1000 / 0.001},
                                       "Velocity resolution"),
    ("sampling", "adc_bits"): (lambda s: {"lsb_nm": 1.0}, "Torque per code"),
    ("nonlinear", "afc"): (lambda s: {"setup": {"controller": {"afc": {"omega_rad_s": 7.0, "gain": 10.0}}}},
                           "Cancellation ratio"),
    ("nonlinear", "rc"): (lambda s: {"setup": {"controller": {"rc": {"period_s": 13.0, "cutoff_rad_s": 8.0}}}},
                          "Error decay"),
    ("nonlinear", "acfc"): (lambda s: {"setup": {"controller": {"pid": {"kp": 0.3, "kd": 0.0}}}},
                            "End-of-step error"),
    ("nonlinear", "spalc"): (lambda s: {"setup": {"controller": {"spalc": {"gain": 0.0}}}}, "Error decay over cycles"),
    ("nonlinear", "smc"): (lambda s: {"setup": {"controller": {"smc": {"law": "switching", "k": 4.0}}}},
                           "Chattering"),
    ("loadcell_calibration", "calibration"): (
        lambda s: {**reference("loadcell_calibration").answer("calibration", s), "offset_counts": 0.0},
        "Calibration error"),
    # The hysteresis read as the return-to-zero error: half the band.
    ("loadcell_calibration", "cell"): (
        lambda s: {**(a := reference("loadcell_calibration").answer("cell", s)),
                   "hysteresis_pct_fs": a["hysteresis_pct_fs"] / 2}, "Hysteresis"),
    ("load_emulation", "inertia"): (lambda s: {"setup": {"controller": {"lv": {"speed_gain_per_s": 0.0}}}},
                                    "Speed error"),
    ("load_emulation", "backlash"): (lambda s: {"setup": {"controller": {"lv": {"speed_gain_per_s": 0.0,
                                                                                "angle_gain_per_s2": 0.0}}}},
                                     "Angle error"),
    ("loadcell_calibration", "natural_frequency"): (lambda s: {"frequency_hz": 200.0}, "Natural frequency"),
    # A P controller: no integrator, so the speed settles short of the reference.
    ("pid_tuning", "speed_code"): (lambda s: {"code": reference("pid_tuning").pi_code(4.0, 0.0)},
                                   "Steady-state error"),
    # AFC tuned to the nominal 2 rad/s load whatever the bench's is (ada's is not 2): no cancellation.
    ("nonlinear", "afc_code"): (lambda s: {"code": reference("nonlinear").afc_code(
        2.0 if labs.variant_setup(labs.builtin_sheet("nonlinear"), s)["load.profile.omega_rad_s"] != 2.0 else 3.0)},
        "Cancellation ratio"),
}


@pytest.mark.parametrize(("lab", "task"), [k for k in TASKS if k in WRONG])
def test_a_plausible_wrong_answer_gets_the_specific_feedback(lab, task):
    make, phrase = WRONG[(lab, task)]
    g = grade(lab, task, "ada", make("ada"))
    assert g.score < 1.0
    assert any(phrase in f and "asked" in f for f in failed(g)), failed(g)


def test_a_tap_window_from_another_setup_is_a_format_error():
    ref = reference("loadcell_calibration")
    rec = ref.recording("tap", "ada")
    other = labs.Recording(rec.samples, rec.columns, {**rec.setup, "rig.daq.bits": 12})
    with pytest.raises(labs.SubmissionFormatError) as exc:
        grade("loadcell_calibration", "tap", "ada", ref.answer("tap", "ada"), other)
    assert exc.value.field == "recording.setup.rig.daq.bits"
    # Someone else's rig is another setup too: the window must be the student's own variant.
    with pytest.raises(labs.SubmissionFormatError):
        grade("loadcell_calibration", "tap", "ada", ref.answer("tap", "ada"), ref.recording("tap", "bo.chen"))


def test_a_tap_window_after_the_ringing_has_died_reads_the_noise_and_says_so():
    """The student's own noisy recording, a window where the housing has stopped ringing: what peaks
    there is the cell's noise, not its natural frequency."""
    ref = reference("loadcell_calibration")
    rec = ref.tap_recording(labs.variant_setup(labs.builtin_sheet("loadcell_calibration"), "ada"), quiet=False)
    g = grade("loadcell_calibration", "tap", "ada", {"window": {"start_s": 0.25, "end_s": 0.4}}, rec)
    assert g.score == 0.0
    (check,) = g.checks
    assert abs(check.value / check.target - 1) > 0.1 and "Ring frequency" in check.feedback
    assert "asked" in check.feedback
    # The same recording, the window on the ringing — 0.2 s, or the 0.35 s from the tap that zero crossings
    # read 12–50 % high: full marks — the noise alone did not fail it.
    for start, end in ((0.0, 0.2), (0.02, 0.37), (0.0, 0.4)):
        ok = grade("loadcell_calibration", "tap", "ada", {"window": {"start_s": start, "end_s": end}}, rec)
        assert ok.score == 1.0, (start, end, failed(ok))


def _malformed(lab: str, task: str) -> tuple[object, str]:
    t = labs.builtin_sheet(lab).task(task)
    if t.kind == "answer":
        return {t.fields[0].name: "lots"}, t.fields[0].name
    if t.kind == "setup":
        return {"setup": {"controller": {"kind": "open_loop"}}}, "setup.controller.kind"
    if t.kind == "code":  # found in the sandbox, before any step: no attempt spent
        return {"code": "class Controller:\n    def step(self, t, m)\n        return 0.0\n"}, "code"
    return {"window": {"start_s": 0.2, "end_s": 0.1}}, "window.end_s"


@pytest.mark.parametrize(("lab", "task"), TASKS)
def test_a_malformed_answer_is_a_format_error_naming_the_field(lab, task):
    answer, field = _malformed(lab, task)
    with pytest.raises(labs.SubmissionFormatError) as exc:
        grade(lab, task, "ada", answer, recording_for(lab, task, "ada"))
    assert exc.value.field == field
