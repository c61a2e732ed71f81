"""The instructor's answers: the paper's settings, with AFC's ω₁ set to the student's load."""

from __future__ import annotations

from typing import Any

from sim.settings.spec import number

from ... import builtin_sheet
from ...variants import VariantSource, variant_setup

#: The built-in PID (derivative on the measurement, filtered; anti-windup) plus AFC, as a student writes it.
AFC_CODE = '''
import math

OMEGA = {omega!r}  # my load's frequency, measured on my bench (rad/s)
GAIN = 10.0


class Controller:
    def reset(self, params):
        self.dt = params["sample_period_s"]
        self.kp, self.ki = params["controller.pid.kp"], params["controller.pid.ki"]
        self.kd, self.n = params["controller.pid.kd"], params["controller.pid.derivative_filter_rad_s"]
        self.u_min, self.u_max = params["u_min_v"], params["u_max_v"]
        self.integral = self.dterm = self.theta1 = self.theta2 = 0.0
        self.y_prev = None

    def step(self, t, m):
        y = m.velocity_rad_s
        e = m.reference - y
        phi1, phi2 = math.cos(OMEGA * t), math.sin(OMEGA * t)
        feedforward = self.theta1 * phi1 + self.theta2 * phi2
        # theta' = -g (omega - r) phi: drives theta to the load's Fourier coefficients at OMEGA.
        self.theta1 += GAIN * self.dt * e * phi1
        self.theta2 += GAIN * self.dt * e * phi2
        if self.y_prev is None:
            self.y_prev = y
        self.dterm = (self.dterm - self.kd * self.n * (y - self.y_prev)) / (1.0 + self.n * self.dt)
        self.y_prev = y
        raw = self.kp * e + self.integral + self.dterm + feedforward
        u = min(max(raw, self.u_min), self.u_max)
        if u == raw or (raw > u) != (e > 0.0):
            self.integral += self.ki * e * self.dt
        return u
'''


def afc_code(omega_rad_s: float) -> str:
    return AFC_CODE.replace("{omega!r}", repr(float(omega_rad_s)))


#: The answers that need nothing from the bench: the paper's settings.
ANSWERS_FIXED: dict[str, dict[str, Any]] = {
    "rc": {"setup": {"controller": {"rc": {"period_s": 20.0, "cutoff_rad_s": 8.0, "gain": 1.0}}}},
    "acfc": {"setup": {"controller": {"pid": {"kp": 5.0, "kd": 0.5}, "acfc": {"k": 10.0, "mu": 1.0}}}},
    "smc": {"setup": {"controller": {"smc": {"law": "boundary_layer", "a1": 1.0, "kv": 0.1, "kc": 2.0,
                                             "ks": 2.0, "boundary_layer": 2.0}}}},
}


def answer(task_id: str, student: str, source: VariantSource | None = None) -> dict[str, Any]:
    v = variant_setup(builtin_sheet("nonlinear"), student, source)
    pid = {"kp": 12.0, "ki": 4.0, "kd": 4.0, "derivative_filter_rad_s": 20.0}
    answers: dict[str, dict[str, Any]] = {
        "afc": {"setup": {"controller": {"pid": pid, "afc": {"omega_rad_s": v["load.profile.omega_rad_s"],
                                                             "gain": 10.0}}}},
        **ANSWERS_FIXED,
        "spalc": {"setup": {"controller": {"spalc": {"alpha": 3.0, "lam": 3.0, "gain": 3.0},
                                           "plant_gain": v["rig.motor.gain_rad_s_per_v"],
                                           "plant_time_constant_s": v["rig.motor.time_constant_s"]}}},
        "afc_code": {"code": afc_code(number(v, "load.profile.omega_rad_s"))},
    }
    return answers[task_id]
