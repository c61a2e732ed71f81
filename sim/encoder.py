"""The optical encoder (Lucas Ledex S-9974-1024): 1024 lines, ×4 quadrature."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ._jit import kernel
from .errors import SettingError
from .settings.declared import Declared


@dataclass(frozen=True)
class EncoderParams(Declared):
    lines: int = 1024
    quadrature: int = 4
    enabled: bool = True

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.quadrature not in (1, 2, 4):
            raise SettingError(self.path_of("quadrature"), f"must be 1, 2 or 4 counts a line, got {self.quadrature!r}")

    @property
    def counts_per_rev(self) -> int:
        return self.lines * self.quadrature

    @property
    def resolution_rad(self) -> float:
        return 2.0 * math.pi / self.counts_per_rev


@kernel
def measure_angle(theta_rad, resolution_rad, enabled):
    """Angle the encoder reports: whole counts since power-up, in radians."""
    if not enabled:
        return theta_rad
    return math.floor(theta_rad / resolution_rad) * resolution_rad
