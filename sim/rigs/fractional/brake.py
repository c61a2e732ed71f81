"""The hysteresis brake (Magtrol HB series) and its coil.

Torque is proportional to the coil current's magnitude, independent of
speed, available at zero slip and always opposing motion. Magnetic
hysteresis is a Prandtl–Ishlinskii model: a weighted sum of play operators
on the *signed* coil current, all at rest after a reset (a demagnetised
rotor), ``T_cap = K·|a₀·i + Σ aⱼ·pⱼ(i)|``. The radii rⱼ·I_rated spread
evenly up to ``hysteresis_current_fraction`` of the rated current; equal
weights aⱼ make the major loop ``hysteresis_fraction`` of rated torque wide,
and a₀ puts the rising branch from rest through rated torque at rated
current. So the curve from rest starts at the origin, the residual torque
grows with the excursion's peak (half the width after a full swing), minor
loops are narrower than the major one, a decaying alternating current
demagnetises, and a polarity reversal loses torque until the remanence is
overcome. Neither the width nor the radii nor the coil's time constant are
in Magtrol's datasheet: they are defaults to be measured on a real rig.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..._jit import kernel
from ...errors import SettingError
from ...settings.declared import Declared

MODES = ("physical", "emulated")
MODE_PHYSICAL, MODE_EMULATED = range(2)
#: Plays of the Prandtl–Ishlinskii model: ten clamps a step keep the kernel
#: near its plain cost, and ten steps of radius already look like a smooth loop.
N_PLAYS = 10
#: Copper's temperature coefficient of resistance near room temperature (1/K).
COPPER_PER_K = 0.0039
#: The temperature the coil's rated resistance is given at (°C).
RATED_AT_C = 25.0


@dataclass(frozen=True)
class BrakeParams(Declared):
    """Defaults: the HB-140 (1.00 N·m at 253 mA, 95 Ω, drag 4.94 mN·m at 1000 rpm).

    Not in the datasheet, so defaults to be measured on a real rig: the coil's
    time constant (20 ms), the major loop's width (5 % of rated torque) and the
    plays' reach (half the rated current: a₀ = 0.925, so the curve from rest
    stays within 7.5 % of linear, and a ripple of a tenth of rated current, as
    the AFC load's, sees a loop about 1 % as wide as the major one).
    """

    mode: str = "emulated"
    rated_torque_nm: float = 1.00
    rated_current_a: float = 0.253
    coil_resistance_ohm: float = 95.0
    coil_time_constant_s: float = 0.020
    coil_limit_v: float = 24.0
    coil_temperature_c: float = RATED_AT_C
    hysteresis_fraction: float = 0.05
    hysteresis_current_fraction: float = 0.5
    drag_nm_at_1000rpm: float = 4.94e-3
    rotor_inertia_kg_m2: float = 1.03e-4
    stick_band_rad_s: float = 1.0e-3

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.play_weights()[0] < 0:
            r = self.hysteresis_current_fraction
            raise SettingError(self.path_of("hysteresis_fraction"),
                               f"a loop {self.hysteresis_fraction:g} of rated torque wide needs plays reaching "
                               f"further than {r:g} of rated current (at most {r / (1 - r / 2):.3g} wide with them)")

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

    def play_radii_a(self) -> tuple[float, ...]:
        """The plays' radii (A): evenly spread, (j − ½)/N of the reach."""
        reach = self.hysteresis_current_fraction * self.rated_current_a
        return tuple((j + 0.5) * reach / N_PLAYS for j in range(N_PLAYS))

    def play_weights(self) -> tuple[float, ...]:
        """``(a₀, a₁ … a_N)``: the linear weight and the plays' (per unit of current).

        A play of radius r contributes 2r to the width of the loop between
        saturating swings, so equal weights w / (2 Σ r) make it w wide; on the
        rising branch from rest play j sits at i − rⱼ, so a₀ = 1 − Σ aⱼ(1 − rⱼ)
        gives the rated torque at the rated current. Width 0 leaves a₀ = 1 and
        every aⱼ = 0: exactly K·|i|.
        """
        radii = [r / self.rated_current_a for r in self.play_radii_a()]
        a = self.hysteresis_fraction / (2.0 * sum(radii))
        return (1.0 - sum(a * (1.0 - r) for r in radii), *([a] * N_PLAYS))

    @property
    def coil_resistance_hot_ohm(self) -> float:
        """The coil's resistance at its temperature (copper, +0.39 %/K): under voltage drive a warm
        coil draws less current and the brake loses torque, which is why Magtrol recommends current
        drive. The rig's software still converts torque to volts with the rated resistance."""
        return self.coil_resistance_ohm * (1.0 + COPPER_PER_K * (self.coil_temperature_c - RATED_AT_C))

    def coil_pole(self, dt_s: float) -> float:
        # L/R: the time constant is given at the rated resistance, the inductance does not drift.
        hot = self.coil_resistance_hot_ohm
        tau = self.coil_time_constant_s
        if hot != self.coil_resistance_ohm:
            tau = tau * self.coil_resistance_ohm / hot
        return math.exp(-dt_s / tau)


#: The brake that was on the shaft when the paper identified the plant.
IDENTIFIED_WITH = BrakeParams()


@kernel
def coil_voltage_for(torque_nm, torque_per_amp, resistance_ohm, limit_v):
    """Static inverse: the coil voltage whose steady current gives |torque|.

    Never negative: the rig's brake channel uses 0…+10 V of its ±10 V DAC (the
    board refuses a negative brake command), so the rig never reverses the
    coil; the model itself takes either polarity."""
    v = abs(torque_nm) / torque_per_amp * resistance_ohm
    return v if v < limit_v else limit_v


@kernel
def hysteresis(state, s0, row, r0, n_plays, current_a, torque_per_amp):
    """Prandtl–Ishlinskii: the brake's torque capacity (N·m) for coil current ``current_a``.

    ``state[s0 : s0 + n_plays]`` are the plays' outputs (A), updated in place;
    ``row[r0]`` is a₀, ``row[r0 + 1 + j]`` play j's radius (A) and
    ``row[r0 + 1 + N_PLAYS + j]`` its weight. Each play moves only once the
    current leaves its band. ``n_plays = 0`` (no hysteresis) is K·|i|.
    The one implementation: the fused kernel, the stepwise rig and the tests'
    Python reference (``hysteresis.py_func``) all call it.
    """
    total = row[r0] * current_a
    for j in range(n_plays):
        radius = row[r0 + 1 + j]
        play = state[s0 + j]
        if current_a - radius > play:
            play = current_a - radius
        elif current_a + radius < play:
            play = current_a + radius
        state[s0 + j] = play
        total += row[r0 + 1 + N_PLAYS + j] * play
    return torque_per_amp * abs(total)
