"""Adaptive Coulomb friction compensation (Friedland & Park 1992).

The plant in volts is ``m v' = w − a sgn v`` with ``m = τ/K`` and
``w = u − v/K`` the part of the input not spent on friction. The observer
``â = z − k|v|^μ``, ``z' = (kμ/m)|v|^(μ−1)(w − â sgn v) sgn v`` makes the
estimation error decay as ``(a − â)' = −(kμ/m)|v|^(μ−1)(a − â)``.
"""

from __future__ import annotations

from dataclasses import dataclass

from .._jit import kernel
from ..scalar import sign
from ..settings.declared import Declared
from .layout import C_ACFC_K, C_ACFC_MU, C_PLANT_K, C_PLANT_M, S_AHAT, S_STARTED, S_Z


@dataclass(frozen=True)
class ACFCParams(Declared):
    k: float = 10.0
    mu: float = 1.0


@kernel
def acfc_estimate(c, s, v):
    """â from the observer state and the measured velocity."""
    if s[S_STARTED] == 0.0:
        s[S_Z] = c[C_ACFC_K] * abs(v) ** c[C_ACFC_MU]
    s[S_AHAT] = s[S_Z] - c[C_ACFC_K] * abs(v) ** c[C_ACFC_MU]
    return s[S_AHAT]


@kernel
def acfc_observe(c, s, v, u_applied, dt):
    """Advance z with the input actually applied over the coming sample."""
    k, mu = c[C_ACFC_K], c[C_ACFC_MU]
    w = u_applied - v / c[C_PLANT_K]
    gain = k * mu * (abs(v) ** (mu - 1.0) if mu != 1.0 else 1.0) / c[C_PLANT_M]
    s[S_Z] += dt * gain * (w - s[S_AHAT] * sign(v)) * sign(v)
