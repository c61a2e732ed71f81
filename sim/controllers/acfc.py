"""Adaptive Coulomb friction compensation (Friedland & Park 1992).

The plant in volts is ``m v' = w − a sgn v`` with ``m = τ/K`` and
``w = u − v/K`` the part of the input not spent on friction. The observer
``â = z − k|v|^μ``, ``z' = (kμ/m)|v|^(μ−1)(w − â sgn v) sgn v`` makes the
estimation error decay as ``(a − â)' = −(kμ/m)|v|^(μ−1)(a − â)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._jit import kernel
from ..scalar import sign
from ..settings.declared import Declared
from .row import COMMON, PARAMETERS, STARTED, STATE, pack_fields


@dataclass(frozen=True)
class ACFCParams(Declared):
    k: float = 10.0
    mu: float = 1.0

    def pack(self, row: np.ndarray, dt_s: float) -> None:
        pack_fields(row, ACFC, self)


ACFC = PARAMETERS.claim("acfc", ACFCParams)
ACFC_STATE = STATE.claim("acfc", ("z", "a_hat"))


@kernel
def acfc_estimate(c, s, v):
    """â from the observer state and the measured velocity."""
    if s[STARTED] == 0.0:
        s[ACFC_STATE.z] = c[ACFC.k] * abs(v) ** c[ACFC.mu]
    s[ACFC_STATE.a_hat] = s[ACFC_STATE.z] - c[ACFC.k] * abs(v) ** c[ACFC.mu]
    return s[ACFC_STATE.a_hat]


@kernel
def acfc_observe(c, s, v, u_applied, dt):
    """Advance z with the input actually applied over the coming sample."""
    k, mu = c[ACFC.k], c[ACFC.mu]
    w = u_applied - v / c[COMMON.plant_k]
    gain = k * mu * (abs(v) ** (mu - 1.0) if mu != 1.0 else 1.0) / c[COMMON.plant_m]
    s[ACFC_STATE.z] += dt * gain * (w - s[ACFC_STATE.a_hat] * sign(v)) * sign(v)
