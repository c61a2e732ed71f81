"""The instructor's answers, worked from the student's bench as the sheet asks."""

from __future__ import annotations

import math
from typing import Any

from sim.settings import number, whole

from ... import builtin_sheet
from ...variants import VariantSource, variant_setup
from . import graders as G


def answer(task_id: str, student: str, source: VariantSource | None = None) -> dict[str, Any]:
    v = variant_setup(builtin_sheet("sampling"), student, source)
    if task_id == "longest_period":
        return {"period_s": G.longest_period_of(v)}
    if task_id == "alias":
        return {"alias_hz": G.alias_of(G.SIGNAL_HZ, 1.0 / number(v, "rig.sample_period_s"))}
    if task_id == "encoder_velocity":
        counts = whole(v, "rig.encoder.lines") * whole(v, "rig.encoder.quadrature")
        return {"resolution_rad_s": 2 * math.pi / (counts * 4 * number(v, "rig.sample_period_s"))}
    lsb_v = 2 * number(v, "rig.daq.loadcell_range_v") / 2 ** whole(v, "rig.daq.bits")
    return {"lsb_nm": lsb_v / number(v, "rig.loadcell.conditioner_v_per_n") * number(v, "rig.loadcell.arm_m")}
