"""The instructor's LV gains: the paper's (the experiments' defaults)."""

from __future__ import annotations

from typing import Any


def answer(task_id: str, student: str) -> dict[str, Any]:
    gains = {"inertia": {"speed_gain_per_s": 50.0, "angle_gain_per_s2": 0.0, "g_hat_factor": 1.2},
             "backlash": {"speed_gain_per_s": 200.0, "angle_gain_per_s2": 2000.0, "g_hat_factor": 1.2}}
    return {"setup": {"controller": {"lv": gains[task_id]}}}
