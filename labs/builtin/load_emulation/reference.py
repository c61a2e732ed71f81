"""The instructor's LV gains: the paper's (the experiments' defaults).

For the inertia, K_ω = 400/s (the default 50/s is too slow for the sheet's
0.003 % from 0.6 s) brings the speed back within a few time constants of
2.5 ms after the kick, and no angle gain — chasing the angle
lost while the load machine was saturated would saturate it again. For the
backlash shaft the angle is what places the gap, so K_θ joins K_ω.
"""

from __future__ import annotations

from typing import Any


def answer(task_id: str, student: str, source: Any = None) -> dict[str, Any]:
    gains = {"inertia": {"speed_gain_per_s": 400.0, "angle_gain_per_s2": 0.0, "g_hat_factor": 1.2},
             "backlash": {"speed_gain_per_s": 200.0, "angle_gain_per_s2": 2000.0, "g_hat_factor": 1.2}}
    return {"setup": {"controller": {"lv": gains[task_id]}}}
