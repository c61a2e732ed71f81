"""The tachometer (Redington 7631): frequency-to-voltage with lag and ripple."""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import SettingError


@dataclass(frozen=True)
class TachParams:
    time_constant_s: float = 0.007
    noise_rad_per_s: float = 0.01
    gain_v_per_rad_s: float = 0.5

    def __post_init__(self) -> None:
        if self.time_constant_s <= 0 or self.gain_v_per_rad_s <= 0 or self.noise_rad_per_s < 0:
            raise SettingError("tach.noise_rad_per_s" if self.noise_rad_per_s < 0 else "tach.time_constant_s",
                               "tach time constant and gain must be positive, noise non-negative")

    def pole(self, dt_s: float) -> float:
        """Discrete pole of the lag at sample period dt (exact for a held input)."""
        return math.exp(-dt_s / self.time_constant_s)
