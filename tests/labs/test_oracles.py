"""Closed-form oracles: the labs' truths and graded numbers against what the physics says they are.

- System identification: the plant is K/(τs+1), so an ideal-sensor voltage step on the student's variant
  settles at K·V and crosses 63.2 % of it at τ — the truths the lab grades the student's K and τ against.
- PID tuning: a P-only velocity loop on that plant leaves a steady-state error of 1/(1 + K·Kp) of the step;
  the grader's steady-state-error check must measure exactly that on the student's own variant.

Tolerances come from the physics, not from the results: the DAC's one code of the step and the transient
left at the end of the run for the gain; one control period plus the amplifier's and the armature's time
constants (the fast poles that delay the slow one) for τ.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import labs
from labs.metrics import TRUTHS, Context
from sim.rigs import RIGS
from sim.settings import number, whole
from sim.trace import Trace

from .conftest import grade

STEP_V = 3.0
#: Eight time constants of the slowest motor (system_id's τ reaches 2 s): w[-1] is the steady speed.
RUN_S = 16.0


def _ideal_sensor_step(values) -> Trace:
    rig = RIGS["fractional"]
    v = rig.validate({"reference.kind": "step", "reference.amplitude": STEP_V, "reference.start_s": 0.0,
                      "rig.velocity_source": "ideal"}, base=values)
    n = int(round(RUN_S / rig.sample_period_s(v)))
    return Trace.from_array(rig.columns, rig.batch([rig.config(v)], np.random.default_rng(0)).advance(n)[0])


def test_system_id_truths_are_the_step_responses_k_v_and_63_percent_time(student):
    values = labs.variant_setup(labs.builtin_sheet("system_id"), student)
    ctx = Context(values)
    k, tau = TRUTHS["motor_gain"](ctx), TRUTHS["motor_time_constant"](ctx)
    tr = _ideal_sensor_step(values)
    t, w = tr["t"], tr["velocity"]
    dt = number(values, "rig.sample_period_s")
    dac_lsb_v = 2 * number(values, "rig.daq.dac_range_v") / 2 ** whole(values, "rig.daq.bits")
    steady = float(w[-1])
    assert steady == pytest.approx(k * STEP_V, rel=dac_lsb_v / STEP_V + math.exp(-RUN_S / tau))
    fast = number(values, "rig.motor.amplifier_lag_s") + \
        number(values, "rig.motor.inductance_h") / number(values, "rig.motor.resistance_ohm")
    t63 = float(t[np.argmax(w >= (1 - math.exp(-1)) * steady)])
    assert t63 == pytest.approx(tau, abs=dt + fast)


@pytest.mark.parametrize("kp", [4.0, 8.0])
def test_a_p_only_speed_loop_leaves_one_over_one_plus_k_kp(student, kp):
    values = labs.variant_setup(labs.builtin_sheet("pid_tuning"), student)
    k = number(values, "rig.motor.gain_rad_s_per_v")
    tau = number(values, "rig.motor.time_constant_s")
    g = grade("pid_tuning", "speed_step", student, {"setup": {"controller": {"pid": {"kp": kp, "ki": 0.0,
                                                                                    "kd": 0.0}}}})
    # On the student's own motor (not the range's slowest or fastest), without a brake load.
    unloaded = [c for c in g.checks if c.name == "steady-state error" and "brake" not in c.scenario
                and "motor" not in c.scenario]
    assert len(unloaded) == 5
    expected_pct = 100.0 / (1.0 + k * kp)
    # What is left of the transient after 3.6 s (closed-loop pole at (1 + K·Kp)/τ) and of the tachometer's
    # noise over the 0.2 s the metric averages: far below 0.1 % of the step.
    assert math.exp(-3.6 * (1 + k * kp) / tau) < 1e-4
    for c in unloaded:
        assert c.value == pytest.approx(expected_pct, abs=0.1), c.feedback
