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

from .._jit import kernel
from ..errors import SettingError
from ..settings.declared import Declared
from .layout import C_DERIV_ON_ERROR, C_DFILT, C_KD, C_KI, C_KP, C_UMAX, C_UMIN, S_DTERM, S_INTEG, S_STARTED, S_YPREV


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
    if c[C_DERIV_ON_ERROR] != 0.0:
        y = -e
    if s[S_STARTED] == 0.0:
        s[S_YPREV] = y
    n = c[C_DFILT]
    s[S_DTERM] = (s[S_DTERM] - c[C_KD] * n * (y - s[S_YPREV])) / (1.0 + n * dt)
    s[S_YPREV] = y
    raw = c[C_KP] * e + s[S_INTEG] + s[S_DTERM] + feedforward
    u = clip(raw, c[C_UMIN], c[C_UMAX])
    if u == raw or (raw > u) != (e > 0.0):
        s[S_INTEG] += c[C_KI] * e * dt
    return u
