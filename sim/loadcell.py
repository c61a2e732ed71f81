"""The brake housing on its load cell (MDB-10): a mass on a spring, with or
without the damper cylinder. The housing feels the brake's reaction torque;
the cell reports the spring force ``F = k r φ``."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import SettingError
from .motor import discretise


@dataclass(frozen=True)
class LoadCellParams:
    arm_m: float = 0.1
    housing_inertia_kg_m2: float = 2.0e-3
    natural_frequency_hz: float = 100.0
    damper: bool = True
    damping_ratio_with_damper: float = 0.5
    damping_ratio_without_damper: float = 0.05
    full_scale_n: float = 44.5
    conditioner_v_per_n: float = 0.1
    noise_n: float = 0.02

    def __post_init__(self) -> None:
        for name in ("arm_m", "housing_inertia_kg_m2", "natural_frequency_hz", "full_scale_n",
                     "conditioner_v_per_n"):
            if not getattr(self, name) > 0:
                raise SettingError(f"loadcell.{name}", "must be positive")
        if self.noise_n < 0:
            raise SettingError("loadcell.noise_n", "must be non-negative")

    @property
    def damping_ratio(self) -> float:
        return self.damping_ratio_with_damper if self.damper else self.damping_ratio_without_damper

    @property
    def angular_stiffness_nm_per_rad(self) -> float:
        return self.housing_inertia_kg_m2 * (2 * math.pi * self.natural_frequency_hz) ** 2

    @property
    def force_per_rad(self) -> float:
        """F = k r φ with k r² the angular stiffness."""
        return self.angular_stiffness_nm_per_rad / self.arm_m

    def state_space(self) -> tuple[np.ndarray, np.ndarray]:
        j = self.housing_inertia_kg_m2
        k = self.angular_stiffness_nm_per_rad
        c = 2 * self.damping_ratio * math.sqrt(k * j)
        return np.array([[0.0, 1.0], [-k / j, -c / j]]), np.array([[0.0], [1.0 / j]])

    def discretised(self, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
        return discretise(*self.state_space(), dt_s)
