"""system_id's brake constant at stall: the sheet says to keep the motor turning, and an answer a stalled shaft
gives is told so.

A hysteresis brake holds a stalled shaft: the load cell then reads what the motor pushes, kt·V/R, not the
brake's k·i — so torque over current is k·V/d for a motor at V volts held by a load of d motor-volts (d > V),
anywhere below k. On the physical brake a 3 V motor held by a 6 V load reads half the constant.
"""

from __future__ import annotations

import numpy as np
import pytest

import labs
from labs.builtin.system_id import graders as G
from labs.builtin.system_id import reference as R

from ..conftest import failed

SHEET = labs.builtin_sheet("system_id")
TASK = SHEET.task("brake")


def _k_true(student: str) -> float:
    v = labs.variant_setup(SHEET, student)
    return float(v["rig.brake.rated_torque_nm"]) / float(v["rig.brake.rated_current_a"])


def _seen(student: str, k: float) -> tuple[labs.Grade, dict]:
    g = labs.grade(SHEET, "brake", student, {"k_brake": k})
    return g, labs.visible(g.to_json(), TASK, past_deadline=False)["checks"][0]


def test_the_sheet_says_the_motor_must_keep_turning_and_why():
    text = " ".join(SHEET.body.split())
    assert "Keep the motor turning" in text and "holds the shaft at stall" in text and "motor's torque" in text
    assert TASK.feedback == "immediately" and SHEET.version == "3"


@pytest.mark.parametrize("student", ["ada", "bo.chen"])
def test_a_stall_measurement_reads_low_and_its_feedback_says_why(student):
    """The student's own bench, the physical brake, the motor at 3 V held by a 6 V load: the shaft stops, the
    cell reads the motor's stall torque, and torque over current is V/d = 0.5 of the constant."""
    bench = labs.variant_setup(SHEET, student)
    tr = R._run(dict(bench), {"reference.kind": "constant", "reference.amplitude": 3.0, "load.profile.offset": 6.0,
                              "rig.brake.mode": "physical"}, 3.0)
    late = tr["t"] > 2.0
    assert np.max(np.abs(tr["omega"][late])) == 0.0  # held
    k_stall = float(np.mean(tr["loadcell_force"][late]) * bench["rig.loadcell.arm_m"]
                    / np.mean(tr["coil_current"][late]))
    assert k_stall / _k_true(student) == pytest.approx(0.5, rel=0.02)
    g, seen = _seen(student, k_stall)
    assert g.score == 0.0
    assert not seen["passed"] and G.STALLED in seen["feedback"] and "motor turning" in seen["feedback"]
    # The student's copy names their own number only, never the constant.
    assert seen["target"] is None and f"{_k_true(student):.3g}" not in seen["feedback"]


def test_a_turning_measurement_passes_and_a_wrong_one_above_the_constant_is_not_called_a_stall():
    k = R.answer("brake", "ada")["k_brake"]
    g, seen = _seen("ada", k)
    assert g.score == 1.0 and G.STALLED not in seen["feedback"]
    # Force over current without the 0.1 m arm is ten times the constant: no stall gives that.
    g, seen = _seen("ada", 10 * k)
    assert g.score == 0.0 and G.STALLED not in seen["feedback"] and g.checks[0].hint == ""
    assert "Brake torque constant" in failed(g)[0]
    # The motor off and the brake on: nothing turns the shaft, the cell reads nothing — a stall too.
    assert G.STALLED in _seen("ada", 0.0)[1]["feedback"]
