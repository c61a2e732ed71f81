"""The instructor's answers: gains that meet each task on every variant of ±10 % K and τ.

``PI_CODE`` is the built-in PID with Kd = 0 written as a student's controller: the same operations in
the same order, so it earns the tuned PI's grade, check for check (tests/sandbox/test_grading.py).
"""

from __future__ import annotations

from typing import Any

PI_SPEED = {"kp": 12.0, "ki": 50.0, "kd": 0.0, "derivative_filter_rad_s": 100.0}
PI_CODE = '''
class Controller:
    """A PI speed loop with the built-in PID's anti-windup: integrate unless the output is saturated
    in the direction the error pushes."""

    def reset(self, params):
        self.dt = params["sample_period_s"]
        self.u_min, self.u_max = params["u_min_v"], params["u_max_v"]
        self.kp, self.ki = {kp!r}, {ki!r}
        self.integral = 0.0

    def step(self, t, m):
        e = m.reference - m.velocity_rad_s
        raw = self.kp * e + self.integral
        u = min(max(raw, self.u_min), self.u_max)
        if u == raw or (raw > u) != (e > 0.0):
            self.integral += self.ki * e * self.dt
        return u
'''.format(kp=PI_SPEED["kp"], ki=PI_SPEED["ki"])  # the gains typed once, above
ANSWERS: dict[str, dict[str, Any]] = {
    "speed_step": {"setup": {"controller": {"pid": PI_SPEED}}},
    # PD 10/4, not 4/2: Kp 4 left 1.0–1.4 % steady-state error (1 % asked) on one drawn variant in seven
    # (tests/labs/builtin/test_pid_spec.py grades it on 400 drawn variants).
    "position_step": {"setup": {"controller": {"pid": {"kp": 10.0, "ki": 0.0, "kd": 4.0,
                                                       "derivative_filter_rad_s": 100.0}}}},
    "load_step": {"setup": {"controller": {"pid": PI_SPEED}}},
    "derivative_filter": {"setup": {"controller": {"pid": {**PI_SPEED, "kd": 0.05}}}},
    "speed_code": {"code": PI_CODE},
}


def answer(task_id: str, student: str, source: Any = None) -> dict[str, Any]:
    return ANSWERS[task_id]
