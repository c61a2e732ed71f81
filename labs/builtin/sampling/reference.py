"""The instructor's answers, worked from the student's bench as the sheet asks."""

from __future__ import annotations

import math
from typing import Any

from ... import builtin_sheet
from ...variants import variant_setup
from . import graders as G


def answer(task_id: str, student: str) -> dict[str, Any]:
    v = variant_setup(builtin_sheet("sampling"), student)
    if task_id == "longest_period":
        return {"period_s": G._longest(float(v["rig.motor.gain_rad_s_per_v"]), float(v["rig.motor.time_constant_s"]))}
    if task_id == "alias":
        return {"alias_hz": 100.0}
    if task_id == "encoder_velocity":
        counts = int(v["rig.encoder.lines"]) * int(v["rig.encoder.quadrature"])  # type: ignore[call-overload]
        return {"resolution_rad_s": 2 * math.pi / (counts * 4 * float(v["rig.sample_period_s"]))}
    lsb_v = 2 * float(v["rig.daq.loadcell_range_v"]) / 2 ** int(v["rig.daq.bits"])  # type: ignore[call-overload]
    return {"lsb_nm": lsb_v / float(v["rig.loadcell.conditioner_v_per_n"]) * float(v["rig.loadcell.arm_m"])}
