"""System identification: the truths are the student's own variant, read from the setup in force."""

from __future__ import annotations

from ...metrics import Context, setting_truth, truth

truth("motor_gain")(setting_truth("rig.motor.gain_rad_s_per_v"))
truth("motor_time_constant")(setting_truth("rig.motor.time_constant_s"))


@truth("brake_torque_constant")
def brake_torque_constant(ctx: Context) -> float:
    """N·m per ampere of coil current: rated torque over rated current."""
    return ctx.num("rig.brake.rated_torque_nm") / ctx.num("rig.brake.rated_current_a")
