"""Plug-in repetitive control with a low-pass robustness filter.

``w = q(s)·e^(−sP)·(w + e)`` is added to the error the base controller
sees; ``q = ωc/(s+ωc)``. The loop is stable when ``max|q·S| < 1``, S the
base loop's sensitivity.
"""

from __future__ import annotations

from dataclasses import dataclass

from .._jit import kernel
from ..errors import SettingError
from ..settings.declared import Declared
from .layout import C_RC_GAIN, C_RC_LEN, C_RC_POLE, S_RC_Q, S_RC_W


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


@kernel
def rc_step(c, s, mem, k, e):
    """Return w for this sample and store ``w + gain·e`` for one period on."""
    n = int(c[C_RC_LEN])
    slot = k % n
    delayed = mem[slot] if k >= n else 0.0
    a = c[C_RC_POLE]
    s[S_RC_Q] = a * s[S_RC_Q] + (1.0 - a) * delayed
    w = s[S_RC_Q]
    mem[slot] = w + c[C_RC_GAIN] * e
    s[S_RC_W] = w
    return w
