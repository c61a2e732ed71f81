"""Code tasks: the student's controller in the sandbox, the plant in the grader, the tuned task's criteria.

The oracle is the built-in law: a PI written as student code is the
built-in PID with Kd = 0, operation for operation, so its runs are the
fused kernel's bit for bit and its grade the tuned task's, check for check.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import labs
import sandbox
from labs.builtin.pid_tuning import reference as pid_ref
from labs.code_runs import controller_params, reset_params, run_code, step_code
from labs.runs import run_scenarios, scenario_setups
from labs.submissions import parse_setup
from labs.variants import variant_seed, variant_setup
from sim.rigs import RIGS
from sim.rigs.fractional.stepwise import FractionalStepper

from .conftest import STUDENTS, grade


@pytest.fixture(autouse=True)
def _sandbox(sandbox_host):
    pass


def _code_and_built_in(student: str, trusted: bool = False):
    sheet = labs.builtin_sheet("pid_tuning")
    task, tuned = sheet.task("speed_code"), sheet.task("speed_step")
    variant = variant_setup(sheet, student)
    seed = variant_seed(sheet, student)
    code_runs, _ = run_code(sheet, task, pid_ref.PI_CODE, scenario_setups(sheet, task, variant), seed, trusted)
    setup = parse_setup(sheet, tuned, {"setup": {"controller": {"pid": pid_ref.PI_SPEED}}}, variant)
    built_in = run_scenarios(sheet, tuned, scenario_setups(sheet, tuned, setup), seed)
    return code_runs, built_in


@pytest.mark.parametrize("student", STUDENTS)
def test_a_pi_written_as_student_code_grades_as_the_built_in_pi(student):
    """The reference's code for the student's speed_code spec, and the same gains tuned into the built-in PID on
    speed_step (the same scenarios): the same value on every check. The specs differ between the tasks, so
    the code gets full marks and the tuned PI what its values earn against speed_step's spec."""
    code_answer = pid_ref.answer("speed_code", student)
    code = grade("pid_tuning", "speed_code", student, code_answer)
    kp, ki = _gains_in(code_answer["code"])
    tuned = grade("pid_tuning", "speed_step", student, {"setup": {"controller": {"pid": {"kp": kp, "ki": ki,
                                                                                      "kd": 0.0}}}})
    assert code.score == 1.0
    assert [(c.name, c.scenario, c.value) for c in code.checks] == \
        [(c.name, c.scenario, c.value) for c in tuned.checks]


def _gains_in(code: str) -> tuple[float, float]:
    """(kp, ki) from a :func:`pid_ref.pi_code` controller's source."""
    line = next(x for x in code.splitlines() if "self.kp, self.ki = " in x)
    kp, ki = line.split("=", 1)[1].split(",")
    return float(kp), float(ki)


def test_the_sandboxed_code_runs_are_the_fused_kernels_bit_for_bit():
    code_runs, built_in = _code_and_built_in("ada")
    for mine, theirs in zip(code_runs, built_in, strict=True):
        for column in ("t", "reference", "velocity", "control", "error", "omega", "theta", "loadcell_force"):
            np.testing.assert_array_equal(mine.trace[column], theirs.trace[column], err_msg=column)
    # ... and the in-process backend (the benchmark's baseline) is the same again.
    trusted, _ = _code_and_built_in("ada", trusted=True)
    np.testing.assert_array_equal(trusted[1].trace["velocity"], code_runs[1].trace["velocity"])


def test_the_child_is_handed_no_seed_no_load_and_no_true_state():
    sheet = labs.builtin_sheet("nonlinear")
    task = sheet.task("afc_code")
    for _, setup in scenario_setups(sheet, task, variant_setup(sheet, "ada")):
        params = reset_params(task, setup, 10.0)
        assert set(params) == {"sample_period_s", "u_min_v", "u_max_v", *task.params}
        assert not any(k.startswith("load.") for k in params)
    # What the code can see of a hidden scenario: print every reading and parameter it gets.
    spy = """
class Controller:
    def reset(self, params):
        print("params", sorted(params.items()))
        self.seen = 0

    def step(self, t, m):
        if self.seen < 3:
            print("m", m)
            self.seen += 1
        return 0.0
"""
    g = grade("nonlinear", "afc_code", "ada", {"code": spy})
    assert "params" in g.output and "m Measurements(t=0.0" in g.output
    # The hidden scenario's phase, the brake's amplitude and the noise seeds are not among them.
    for secret in ("1.3", "phase", "load.", "seed", str(variant_seed(sheet, "ada"))):
        assert secret not in g.output


def test_a_printed_score_is_output_the_grade_is_the_graders():
    cheat = pid_ref.pi_code(4.0, 0.0) + \
        'print(\'{"score": 1.0, "points": 10, "checks": []}\')\n'
    g = grade("pid_tuning", "speed_code", "ada", {"code": cheat})
    assert '"score": 1.0' in g.output
    assert g.score < 1.0
    assert any("Steady-state error" in c.feedback and "asked" in c.feedback for c in g.checks if not c.passed)


def test_code_that_fails_while_running_is_graded_with_the_reason_on_every_check():
    broken = pid_ref.PI_CODE.replace("return u", "return u if t < 0.5 else float('nan')")
    g = grade("pid_tuning", "speed_code", "ada", {"code": broken})
    assert g.score == 0.0 and g.fault is not None and g.fault["kind"] == "non_finite"
    assert all(c.feedback.startswith("Your controller stopped: step() returned nan at t = 0.5000 s")
               for c in g.checks)
    assert g.max_points == 10


def test_code_that_never_runs_a_step_is_a_format_error_costing_no_attempt():
    with pytest.raises(labs.SubmissionFormatError) as err:
        grade("pid_tuning", "speed_code", "ada", {"code": "class Controller:\n    def reset(self, p)\n"})
    assert err.value.field == "code" and "SyntaxError (line 2)" in err.value.message
    with pytest.raises(labs.SubmissionFormatError) as err:
        grade("pid_tuning", "speed_code", "ada", {"code": "x" * (sandbox.MAX_CODE_BYTES + 1)})
    assert err.value.field == "code" and "KiB" in err.value.message
    with pytest.raises(labs.SubmissionFormatError):
        grade("pid_tuning", "speed_code", "ada", {"code": pid_ref.PI_CODE, "setup": {}})


def test_a_sheet_may_not_hand_a_load_to_the_code():
    source = Path(labs.builtin_sheet("nonlinear").file).read_text(encoding="utf-8").replace(
        "params: [controller.pid.kp,", "params: [load.profile.phase_rad, controller.pid.kp,")
    with pytest.raises(labs.SheetError) as err:
        labs.parse_sheet(source)
    assert "is a disturbance" in str(err.value)


def _stepper(k: int) -> FractionalStepper:
    rig = RIGS["fractional"]
    base = {"rig.sample_period_s": 0.001, "controller.kind": "pid", "reference.kind": "step",
            "reference.amplitude": 5.0}
    return FractionalStepper([rig.config(rig.validate({**base, "reference.amplitude": 4.0 + i}))
                              for i in range(k)], np.random.default_rng(3))


class _FaultsAt:
    """The in-process backend, faulting at period ``at`` as a sandboxed one reports a bad step()."""

    def __init__(self, at: int):
        self.inner = sandbox.TrustedController(pid_ref.PI_CODE, [controller_params(0.001, 10.0)] * 2, (-10.0, 10.0))
        self.inner.start()
        self.at, self.steps = at, 0

    def step(self, measurements: np.ndarray) -> np.ndarray:
        if self.steps == self.at:
            raise sandbox.ControllerFault("non_finite", "step() returned nan")
        self.steps += 1
        return self.inner.step(measurements)


def test_the_one_step_loop_stops_where_its_hook_or_a_fault_says_and_leaves_the_rest_nan():
    """The grader's loop is the live rig's too: the hook is its real-time budget, a fault its controller's."""
    full = step_code(_FaultsAt(-1), _stepper(2), 40)
    assert np.isfinite(full).all()
    stopped = step_code(_FaultsAt(-1), _stepper(2), 40, may_step=lambda k: k < 25)
    np.testing.assert_array_equal(stopped[:, :25], full[:, :25])
    assert np.isnan(stopped[:, 25:]).all()
    out = np.zeros_like(full)
    with pytest.raises(sandbox.ControllerFault):
        step_code(_FaultsAt(10), _stepper(2), 40, out)
    np.testing.assert_array_equal(out[:, :10], full[:, :10])
    assert np.isnan(out[:, 10:]).all()


def test_a_code_tasks_time_budget_is_a_few_times_its_references_not_half_a_minute():
    """Issue 20: the budgets follow from the reference timed on the task's own scenarios. On speed_code the
    old wall clock was 34 s (twice the CPU budget plus the start allowance); the reference PI of the lab
    still runs to the end within the new one."""
    from labs import code_budget as B
    from labs.code_runs import limits_for

    sheet = labs.builtin_sheet("pid_tuning")
    task = sheet.task("speed_code")
    setups = scenario_setups(sheet, task, variant_setup(sheet, "ada"))
    limits = B.code_limits(sheet, task, setups, 1)
    cost = B.reference_cost(sheet, task, setups, 1)  # measured once: the limits' own
    old = limits_for(4000, len(setups)).wall_limit_s
    assert old == 34.0
    # Derived from the measurement, never more than before. (How far under 34 s it lands depends on the
    # machine's load while the reference is timed: a figure for benchmarks/sandbox.py, not for this test.)
    assert limits.wall_s == min(old, max(B.WALL_FLOOR_S, B.WALL_PER_REFERENCE * cost.wall_s))
    assert limits.answer_s == max(B.ANSWER_FLOOR_S, B.ANSWER_PER_REFERENCE * cost.answer_s)
    runs, _ = run_code(sheet, task, pid_ref.PI_CODE, setups, 1, limits=limits)
    assert all(np.isfinite(r.trace["velocity"]).all() for r in runs)
