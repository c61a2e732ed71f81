"""System identification: the truths are the student's own variant, read from the setup in force."""

from __future__ import annotations

from ...metrics import Context, hint, metric, setting_truth, truth

truth("motor_gain")(setting_truth("rig.motor.gain_rad_s_per_v"))
truth("motor_time_constant")(setting_truth("rig.motor.time_constant_s"))


@truth("brake_torque_constant")
def brake_torque_constant(ctx: Context) -> float:
    """N·m per ampere of coil current: rated torque over rated current."""
    return ctx.num("rig.brake.rated_torque_nm") / ctx.num("rig.brake.rated_current_a")


#: What the feedback adds to an answer a stalled shaft would give (no number: the truth stays hidden).
STALLED = ("It matches a measurement at stall: a hysteresis brake holds a stalled shaft, and the load cell then "
           "reads the motor's torque, not the brake's — measure with the motor turning")


@hint("brake_torque_constant")
def stalled(answer: float, true: float) -> str:
    """A stall measurement: with the shaft held, the cell reads the drive's torque kt·V/R, which is below the
    brake's k·i (or the brake would not hold), so torque over current lands anywhere in [0, k): the answer
    matches one when it is below the constant and not negative."""
    return STALLED if 0.0 <= answer < true else ""


@metric("motor_model_error", "answer", "", "Model error", distance=True)
def motor_model_error(ctx: Context, k_tolerance_pct: float, tau_tolerance_pct: float) -> float:
    """The worse of K's and τ's relative errors, each over its tolerance: ≤ 1 when both are within theirs.

    One number for the pair, so the student reads one verdict for the model: a verdict per parameter
    lets a blind guesser search each range alone.
    """
    k_err = abs(float(ctx.answer["K"]) / ctx.num("rig.motor.gain_rad_s_per_v") - 1.0) * 100.0
    tau_err = abs(float(ctx.answer["tau"]) / ctx.num("rig.motor.time_constant_s") - 1.0) * 100.0
    return max(k_err / k_tolerance_pct, tau_err / tau_tolerance_pct)
