"""Sliding-mode control of the emulated pendulum (Khalil's example).

Surface ``s = a₁x₁ + x₂`` with ``x₁ = θ − θ_ref``, ``x₂ = ω``. Law 1:
``u = −k sgn s``. Law 2 splits off the continuous part so the switching
term is smaller: ``u = −k_v x₂ + k_c cos x₁ − k_s sgn s``. Law 3 is law 2
with ``sat(s/φ)`` in place of ``sgn s`` (boundary layer).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .._jit import kernel
from ..scalar import sign
from ..settings.declared import Declared
from .layout import C_SMC_A1, C_SMC_K, C_SMC_KC, C_SMC_KS, C_SMC_KV, C_SMC_LAW, C_SMC_PHI, S_SURFACE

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


@kernel
def smc_step(c, s, x1, x2):
    surface = c[C_SMC_A1] * x1 + x2
    s[S_SURFACE] = surface
    law = int(c[C_SMC_LAW])
    if law == 0:
        return -c[C_SMC_K] * sign(surface)
    continuous = -c[C_SMC_KV] * x2 + c[C_SMC_KC] * math.cos(x1)
    if law == 1:
        return continuous - c[C_SMC_KS] * sign(surface)
    sat = surface / c[C_SMC_PHI]
    if sat > 1.0:
        sat = 1.0
    elif sat < -1.0:
        sat = -1.0
    return continuous - c[C_SMC_KS] * sat
