"""The instructor's answers: gains that meet each task on every variant of ±10 % K and τ."""

from __future__ import annotations

from typing import Any

PI_SPEED = {"kp": 8.0, "ki": 40.0, "kd": 0.0, "derivative_filter_rad_s": 100.0}
ANSWERS: dict[str, dict[str, Any]] = {
    "speed_step": {"setup": {"controller": {"pid": PI_SPEED}}},
    "position_step": {"setup": {"controller": {"pid": {"kp": 4.0, "ki": 0.0, "kd": 2.0,
                                                       "derivative_filter_rad_s": 100.0}}}},
    "load_step": {"setup": {"controller": {"pid": PI_SPEED}}},
    "derivative_filter": {"setup": {"controller": {"pid": {**PI_SPEED, "kd": 0.05}}}},
}


def answer(task_id: str, student: str) -> dict[str, Any]:
    return ANSWERS[task_id]
