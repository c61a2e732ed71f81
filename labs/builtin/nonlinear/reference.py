"""The instructor's answers: the paper's settings, with AFC's ω₁ set to the student's load."""

from __future__ import annotations

from typing import Any

from ... import builtin_sheet
from ...variants import variant_setup


def answer(task_id: str, student: str) -> dict[str, Any]:
    v = variant_setup(builtin_sheet("nonlinear"), student)
    pid = {"kp": 12.0, "ki": 4.0, "kd": 4.0, "derivative_filter_rad_s": 20.0}
    answers: dict[str, dict[str, Any]] = {
        "afc": {"setup": {"controller": {"pid": pid, "afc": {"omega_rad_s": v["load.profile.omega_rad_s"],
                                                             "gain": 10.0}}}},
        "rc": {"setup": {"controller": {"rc": {"period_s": 20.0, "cutoff_rad_s": 8.0, "gain": 1.0}}}},
        "acfc": {"setup": {"controller": {"pid": {"kp": 5.0, "kd": 0.5}, "acfc": {"k": 10.0, "mu": 1.0}}}},
        "spalc": {"setup": {"controller": {"spalc": {"alpha": 3.0, "lam": 3.0, "gain": 3.0},
                                           "plant_gain": v["rig.motor.gain_rad_s_per_v"],
                                           "plant_time_constant_s": v["rig.motor.time_constant_s"]}}},
        "smc": {"setup": {"controller": {"smc": {"law": "boundary_layer", "a1": 1.0, "kv": 0.1, "kc": 2.0,
                                                 "ks": 2.0, "boundary_layer": 2.0}}}},
    }
    return answers[task_id]
