"""The instructor's answers: the paper's settings, each set to what is the student's own — AFC's ω₁ to their
load's frequency, RC's memory to their reference's period, SPALC's trajectory period to their amplitude and its
plant model to their motor, SMC's gravity compensation to their pendulum's weight."""

from __future__ import annotations

import math
from typing import Any

from sim.settings import number

from ... import builtin_sheet
from ...variants import VariantSource, task_specs, variant_setup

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


#: The paper's gains of each scheme; what is the student's own is added per student (:func:`answer`).
PID = {"kp": 12.0, "ki": 4.0, "kd": 4.0, "derivative_filter_rad_s": 20.0}
#: RC's robustness filter: the paper's fastest ωc (its three are 4, 8 and 16 rad/s), the least lag.
RC_CUTOFF_RAD_S = 16.0
#: Law 3's boundary layer φ, the paper's: in the layer, law 3 is a PD (k_s·a₁/φ = 1 V/rad, k_v + k_s/φ = 1.1 V·s/rad)
#: with the gravity compensated, so k_c off by Δ V leaves x₁ = φ·Δ/(k_s·a₁) = Δ rad.
BOUNDARY_LAYER = 2.0
SPALC_GAINS = {"alpha": 3.0, "lam": 3.0, "gain": 3.0}
ACFC = {"pid": {"kp": 5.0, "kd": 0.5}, "acfc": {"k": 10.0, "mu": 1.0}}


def rc_memory_s(omega_rad_s: float, cutoff_rad_s: float = RC_CUTOFF_RAD_S) -> float:
    """RC's memory for a reference of frequency ω: one period less q(s)'s lag, 1/ωc at low frequency, so the
    stored error comes back one whole period later (measured: the decay is least there, 0.016–0.031)."""
    return 2 * math.pi / omega_rad_s - 1.0 / cutoff_rad_s


def rc(omega_rad_s: float) -> dict[str, Any]:
    return {"setup": {"controller": {"rc": {"period_s": rc_memory_s(omega_rad_s), "cutoff_rad_s": RC_CUTOFF_RAD_S,
                                            "gain": 1.0}}}}


def spalc(amplitude_rad: float, gain: float, time_constant_s: float) -> dict[str, Any]:
    """SPALC on the student's trajectory: A sin ωt travels 4A a cycle, the period of its state-periodic load."""
    return {"setup": {"controller": {"spalc": {**SPALC_GAINS, "trajectory_period_rad": 4.0 * amplitude_rad},
                                     "plant_gain": gain, "plant_time_constant_s": time_constant_s}}}


def smc(pendulum_gain_v: float) -> dict[str, Any]:
    """Law 3 at the paper's gains, its gravity compensation k_c the pendulum's own weight (volts at 90°)."""
    return {"setup": {"controller": {"smc": {"law": "boundary_layer", "a1": 1.0, "kv": 0.1, "kc": pendulum_gain_v,
                                             "ks": 2.0, "boundary_layer": BOUNDARY_LAYER}}}}


def afc(omega_rad_s: float) -> dict[str, Any]:
    return {"setup": {"controller": {"pid": PID, "afc": {"omega_rad_s": omega_rad_s, "gain": 10.0}}}}


def acfc(gain: float, time_constant_s: float) -> dict[str, Any]:
    """ACFC at the paper's gains on the motor's own model."""
    return {"setup": {"controller": {**ACFC, "plant_gain": gain, "plant_time_constant_s": time_constant_s}}}


def answer(task_id: str, student: str, source: VariantSource | None = None) -> dict[str, Any]:
    sheet = builtin_sheet("nonlinear")
    v = variant_setup(sheet, student, source)
    specs = task_specs(sheet, sheet.task(task_id), student, source)
    k, tau = number(v, "rig.motor.gain_rad_s_per_v"), number(v, "rig.motor.time_constant_s")
    omega = number(v, "load.profile.omega_rad_s")
    answers = {
        "afc": lambda: afc(omega),
        "rc": lambda: rc(specs["omega"]),
        "acfc": lambda: acfc(k, tau),
        "spalc": lambda: spalc(specs["amplitude"], k, tau),
        "smc": lambda: smc(number(v, "load.pendulum.gain_v")),
        "afc_code": lambda: {"code": afc_code(omega)},
    }
    return answers[task_id]()
