"""The hysteresis brake (Magtrol HB series) and its coil.

Torque is proportional to the coil current's magnitude, independent of
speed, available at zero slip and always opposing motion. Magnetic
hysteresis is a play operator on the torque: rising and falling currents
follow different branches and a residual torque stays after a large swing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ._jit import kernel
from .errors import SettingError

MODES = ("physical", "emulated")
MODE_PHYSICAL, MODE_EMULATED = range(2)


@dataclass(frozen=True)
class BrakeParams:
    """Defaults: the HB-140 (1.00 N·m at 253 mA, 95 Ω, drag 4.94 mN·m at 1000 rpm)."""

    mode: str = "emulated"
    rated_torque_nm: float = 1.00
    rated_current_a: float = 0.253
    coil_resistance_ohm: float = 95.0
    coil_time_constant_s: float = 0.020
    coil_limit_v: float = 24.0
    hysteresis_fraction: float = 0.05
    drag_nm_at_1000rpm: float = 4.94e-3
    rotor_inertia_kg_m2: float = 1.03e-4
    stick_band_rad_s: float = 1.0e-3

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise SettingError("brake.mode", f"must be one of {', '.join(MODES)}, got {self.mode!r}")
        if not (self.rated_torque_nm > 0 and self.rated_current_a > 0 and self.coil_resistance_ohm > 0
                and self.coil_time_constant_s > 0 and self.coil_limit_v > 0):
            raise SettingError("brake.rated_torque_nm",
                               "brake ratings, coil resistance, time constant and limit must be positive")
        if not 0 <= self.hysteresis_fraction < 1 or self.drag_nm_at_1000rpm < 0:
            raise SettingError("brake.hysteresis_fraction", "must be in [0, 1) and drag non-negative")

    @property
    def torque_per_amp(self) -> float:
        return self.rated_torque_nm / self.rated_current_a

    @property
    def drag_nm_s_per_rad(self) -> float:
        return self.drag_nm_at_1000rpm / (1000.0 * 2.0 * math.pi / 60.0)

    @property
    def hysteresis_width_nm(self) -> float:
        return self.hysteresis_fraction * self.rated_torque_nm

    def beyond_identified(self) -> tuple[float, float]:
        """Drag (N·m·s/rad) and rotor inertia (kg·m²) beyond the HB-140's,
        which the identified plant 1.52/(1.01s+1) already contains."""
        ref = IDENTIFIED_WITH
        return (self.drag_nm_s_per_rad - ref.drag_nm_s_per_rad,
                self.rotor_inertia_kg_m2 - ref.rotor_inertia_kg_m2)

    def coil_pole(self, dt_s: float) -> float:
        return math.exp(-dt_s / self.coil_time_constant_s)


#: The brake that was on the shaft when the paper identified the plant.
IDENTIFIED_WITH = BrakeParams()


@kernel
def coil_voltage_for(torque_nm, torque_per_amp, resistance_ohm, limit_v):
    """Static inverse: the coil voltage whose steady current gives |torque|."""
    v = abs(torque_nm) / torque_per_amp * resistance_ohm
    return v if v < limit_v else limit_v


@kernel
def hysteresis(previous_nm, static_nm, width_nm):
    """Play operator: the output moves only once the input leaves its band."""
    half = 0.5 * width_nm
    out = previous_nm
    if static_nm - half > out:
        out = static_nm - half
    elif static_nm + half < out:
        out = static_nm + half
    return out if out > 0.0 else 0.0
