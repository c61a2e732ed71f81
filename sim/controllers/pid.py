"""Discrete PID with a filtered derivative, on the measurement by default.

``u = Kp e + Ki ∫e − Kd·s·N/(s+N)·y``, backward-Euler in the derivative so
it is stable at any sample period; the integrator stops while the output is
saturated in the direction the error pushes (anti-windup). On the
measurement a setpoint step gives no derivative kick; a tracking loop may
want the derivative on the error instead (``derivative_on="error"``), which
adds phase lead on the reference path.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .._jit import kernel
from ..errors import SettingError
from ..settings.declared import Declared
from .row import PARAMETERS, STARTED, STATE, pack_fields

DERIVATIVE_ON = ("measurement", "error")


@dataclass(frozen=True)
class PIDParams(Declared):
    kp: float = 12.0
    ki: float = 4.0
    kd: float = 4.0
    derivative_filter_rad_s: float = 20.0
    u_min_v: float = -10.0
    u_max_v: float = 10.0
    derivative_on: str = "measurement"

    # The law takes any output limits and filter corner (the oracles run it unsaturated, and with a raw
    # difference); a session's settings bound them by the amplifier's supply and a sane corner.
    open_above: ClassVar[tuple[str, ...]] = ("u_max_v", "derivative_filter_rad_s")
    open_below: ClassVar[tuple[str, ...]] = ("u_min_v",)

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.u_min_v < self.u_max_v:
            raise SettingError(self.path_of("u_min_v"), f"must be below {self.path_of('u_max_v')}")

    def pack(self, row: np.ndarray, dt_s: float) -> None:
        pack_fields(row, PID, self, {"derivative_on": DERIVATIVE_ON.index(self.derivative_on)})


PID = PARAMETERS.claim("pid", PIDParams)
PID_STATE = STATE.claim("pid", ("integral", "derivative", "y_prev"))


@kernel
def clip(u, lo, hi):
    if u > hi:
        return hi
    if u < lo:
        return lo
    return u


@kernel
def pid_step(c, s, e, y, feedforward, dt):
    """One PID update; ``feedforward`` is added before the limits."""
    if c[PID.derivative_on] != 0.0:
        y = -e
    if s[STARTED] == 0.0:
        s[PID_STATE.y_prev] = y
    n = c[PID.derivative_filter_rad_s]
    s[PID_STATE.derivative] = (s[PID_STATE.derivative] - c[PID.kd] * n * (y - s[PID_STATE.y_prev])) / (1.0 + n * dt)
    s[PID_STATE.y_prev] = y
    raw = c[PID.kp] * e + s[PID_STATE.integral] + s[PID_STATE.derivative] + feedforward
    u = clip(raw, c[PID.u_min_v], c[PID.u_max_v])
    if u == raw or (raw > u) != (e > 0.0):
        s[PID_STATE.integral] += c[PID.ki] * e * dt
    return u
