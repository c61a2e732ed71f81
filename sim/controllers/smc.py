"""Sliding-mode control of the emulated pendulum (Khalil's example).

Surface ``s = a₁x₁ + x₂`` with ``x₁ = θ − θ_ref``, ``x₂ = ω``. Law 1:
``u = −k sgn s``. Law 2 splits off the continuous part so the switching
term is smaller: ``u = −k_v x₂ + k_c cos x₁ − k_s sgn s``. Law 3 is law 2
with ``sat(s/φ)`` in place of ``sgn s`` (boundary layer).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._jit import kernel
from ..scalar import sign
from ..settings.declared import Declared
from .row import PARAMETERS, STATE, pack_fields

LAWS = ("switching", "reduced", "boundary_layer")


@dataclass(frozen=True)
class SMCParams(Declared):
    law: str = "switching"
    a1: float = 1.0
    k: float = 4.0
    kv: float = 0.1
    kc: float = 2.0
    ks: float = 2.0
    boundary_layer: float = 0.5

    def pack(self, row: np.ndarray, dt_s: float) -> None:
        pack_fields(row, SMC, self, {"law": LAWS.index(self.law)})


SMC = PARAMETERS.claim("smc", SMCParams)
SMC_STATE = STATE.claim("smc", ("surface",))


@kernel
def smc_step(c, s, x1, x2):
    surface = c[SMC.a1] * x1 + x2
    s[SMC_STATE.surface] = surface
    law = int(c[SMC.law])
    if law == 0:
        return -c[SMC.k] * sign(surface)
    continuous = -c[SMC.kv] * x2 + c[SMC.kc] * math.cos(x1)
    if law == 1:
        return continuous - c[SMC.ks] * sign(surface)
    sat = surface / c[SMC.boundary_layer]
    if sat > 1.0:
        sat = 1.0
    elif sat < -1.0:
        sat = -1.0
    return continuous - c[SMC.ks] * sat
