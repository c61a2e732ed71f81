"""Adaptive feedforward cancellation (Bodson, Sacks & Khosla 1994).

``u_afc = θ₁ cos ω₁t + θ₂ sin ω₁t`` with ``θᵢ' = −g·y·φᵢ`` and
``y = ω − r``: with that sign the averaged update drives θ to the
disturbance's Fourier coefficients at ω₁ (the other sign diverges).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .._jit import kernel
from ..settings.declared import Declared
from .layout import C_AFC_GAIN, C_AFC_OMEGA, S_TH1, S_TH2


@dataclass(frozen=True)
class AFCParams(Declared):
    omega_rad_s: float = 2.0
    gain: float = 10.0


@kernel
def afc_step(c, s, y, t, dt):
    """Return this sample's feedforward, then adapt θ from ``y = ω − r``."""
    phi1 = math.cos(c[C_AFC_OMEGA] * t)
    phi2 = math.sin(c[C_AFC_OMEGA] * t)
    u = s[S_TH1] * phi1 + s[S_TH2] * phi2
    g = c[C_AFC_GAIN] * dt
    s[S_TH1] -= g * y * phi1
    s[S_TH2] -= g * y * phi2
    return u
