"""Plug-in repetitive control with a low-pass robustness filter.

``w = q(s)·e^(−sP)·(w + e)`` is added to the error the base controller
sees; ``q = ωc/(s+ωc)``. The loop is stable when ``max|q·S| < 1``, S the
base loop's sensitivity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._jit import kernel
from ..errors import SettingError
from ..settings.declared import Declared
from .row import PARAMETERS, STATE


@dataclass(frozen=True)
class RCParams(Declared):
    period_s: float = 20.0
    cutoff_rad_s: float = 8.0
    gain: float = 1.0

    def memory_samples(self, dt_s: float) -> int:
        n = int(round(self.period_s / dt_s))
        if n < 2:
            raise SettingError("rc.period_s", "rc.period must span at least two samples")
        return n

    def memory_len(self, dt_s: float) -> int:
        return self.memory_samples(dt_s)

    def pack(self, row: np.ndarray, dt_s: float) -> None:
        # The kernel wants the delay in samples and q(s)'s discrete pole, both of the period.
        row[RC.memory_samples] = round(self.period_s / dt_s)  # checked by memory_len where RC runs
        row[RC.pole] = math.exp(-self.cutoff_rad_s * dt_s)
        row[RC.gain] = self.gain


RC = PARAMETERS.claim("rc", ("memory_samples", "pole", "gain"))
RC_STATE = STATE.claim("rc", ("q", "w"))


@kernel
def rc_step(c, s, mem, k, e):
    """Return w for this sample and store ``w + gain·e`` for one period on."""
    n = int(c[RC.memory_samples])
    slot = k % n
    delayed = mem[slot] if k >= n else 0.0
    a = c[RC.pole]
    s[RC_STATE.q] = a * s[RC_STATE.q] + (1.0 - a) * delayed
    w = s[RC_STATE.q]
    mem[slot] = w + c[RC.gain] * e
    s[RC_STATE.w] = w
    return w
