"""Adaptive feedforward cancellation (Bodson, Sacks & Khosla 1994).

``u_afc = θ₁ cos ω₁t + θ₂ sin ω₁t`` with ``θᵢ' = −g·y·φᵢ`` and
``y = ω − r``: with that sign the averaged update drives θ to the
disturbance's Fourier coefficients at ω₁ (the other sign diverges).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._jit import kernel
from ..settings.declared import Declared
from .row import PARAMETERS, STATE, pack_fields


@dataclass(frozen=True)
class AFCParams(Declared):
    omega_rad_s: float = 2.0
    gain: float = 10.0

    def pack(self, row: np.ndarray, dt_s: float) -> None:
        pack_fields(row, AFC, self)


AFC = PARAMETERS.claim("afc", AFCParams)
AFC_STATE = STATE.claim("afc", ("theta1", "theta2"))


@kernel
def afc_step(c, s, y, t, dt):
    """Return this sample's feedforward, then adapt θ from ``y = ω − r``."""
    phi1 = math.cos(c[AFC.omega_rad_s] * t)
    phi2 = math.sin(c[AFC.omega_rad_s] * t)
    u = s[AFC_STATE.theta1] * phi1 + s[AFC_STATE.theta2] * phi2
    g = c[AFC.gain] * dt
    s[AFC_STATE.theta1] -= g * y * phi1
    s[AFC_STATE.theta2] -= g * y * phi2
    return u
