"""The tachometer (Redington 7631): frequency-to-voltage with lag and ripple."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .settings.declared import Declared


@dataclass(frozen=True)
class TachParams(Declared):
    time_constant_s: float = 0.007
    noise_rad_per_s: float = 0.01
    gain_v_per_rad_s: float = 0.5

    def pole(self, dt_s: float) -> float:
        """Discrete pole of the lag at sample period dt (exact for a held input)."""
        return math.exp(-dt_s / self.time_constant_s)
