"""Safety limits of a physical rig: checked on the server before any command is sent, declared to the board.

A command outside a limit is clamped to it and the clamp reported (which
limit, the value asked, the value sent); the unclamped value never leaves
the server. The board is told the limits in CONFIGURE and enforces the ones
it can measure itself (motor voltage, speed: docs/rig-protocol.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from sim.motor import MotorParams
from sim.rigs.fractional.brake import BrakeParams

# Which limit clamped, as bits (a period may trip several).
MOTOR_VOLTAGE = 1 << 0
MOTOR_CURRENT = 1 << 1
SPEED = 1 << 2
BRAKE_POWER = 1 << 3
BRAKE_TEMPERATURE = 1 << 4
SPEED_GUARD = 0.8
SPEED_HOLD = 0.97
NAMES = {MOTOR_VOLTAGE: "motor_voltage_max_v", MOTOR_CURRENT: "motor_current_max_a", SPEED: "speed_max_rad_s",
         BRAKE_POWER: "brake_power_max_w", BRAKE_TEMPERATURE: "brake_temperature_max_c"}


@dataclass(frozen=True)
class SafetyLimits:
    """Defaults for paper 001's rig: the DAC's ±10 V, the motor's stall current at 10 V plus a margin,
    below the tachometer's ±20 rad/s range, the HB-140's 75 W continuous rating and a 100 °C housing."""

    motor_voltage_max_v: float = 10.0
    motor_current_max_a: float = 6.0
    speed_max_rad_s: float = 18.0
    brake_power_max_w: float = 75.0
    brake_temperature_max_c: float = 100.0
    #: Brake housing thermal model for the temperature estimate: ambient, K/W to ambient, J/K.
    ambient_c: float = 25.0
    brake_thermal_resistance_k_per_w: float = 1.0
    brake_heat_capacity_j_per_k: float = 300.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not math.isfinite(value) or (f.name != "ambient_c" and value <= 0):
                raise ValueError(f"limits.{f.name} must be a positive number, got {value!r}")
        if self.brake_temperature_max_c <= self.ambient_c:
            raise ValueError("limits.brake_temperature_max_c must be above limits.ambient_c")


@dataclass(frozen=True)
class Clamped:
    """One period's outputs after the limits: what is sent, and which limits changed it."""

    motor_v: float
    brake_coil_v: float
    flags: int
    message: str | None


class LimitGuard:
    """Clamps each period's outputs to the limits, with the motor and brake models it needs.

    The motor current is estimated from the command and the measured speed,
    ``i = (u − k_e ω)/R``; the brake's torque from its coil voltage at steady
    state, ``T = k_b V/R_coil``; its temperature from a first-order thermal
    model fed the power it dissipates, ``T·|ω| + V²/R_coil``.
    """

    def __init__(self, limits: SafetyLimits, motor: MotorParams, brake: BrakeParams, period_s: float):
        self.limits = limits
        self.motor = motor
        self.brake = brake
        self.period_s = period_s
        self.temperature_c = limits.ambient_c
        self.counts = dict.fromkeys(NAMES.values(), 0)

    def clamp(self, motor_v: float, brake_coil_v: float, omega_rad_s: float) -> Clamped:
        lim, m, b = self.limits, self.motor, self.brake
        flags = 0
        notes = []
        u = motor_v
        if abs(u) > lim.motor_voltage_max_v:
            u = math.copysign(lim.motor_voltage_max_v, u)
            flags |= MOTOR_VOLTAGE
        back_emf = m.torque_const_nm_per_a * omega_rad_s
        lo = back_emf - m.resistance_ohm * lim.motor_current_max_a
        hi = back_emf + m.resistance_ohm * lim.motor_current_max_a
        if not lo <= u <= hi:
            u = min(max(u, lo), hi)
            flags |= MOTOR_CURRENT
        if abs(omega_rad_s) >= SPEED_GUARD * lim.speed_max_rad_s and u * omega_rad_s > 0.0:
            # From 80 % of the limit on, no more than the volts whose steady speed is 97 % of it: the
            # first-order plant then creeps up to that speed instead of overshooting into the board's trip.
            hold = SPEED_HOLD * lim.speed_max_rad_s / m.gain_rad_s_per_v
            if abs(u) > hold:
                u = math.copysign(hold, u)
                flags |= SPEED
        v = max(brake_coil_v, 0.0)
        speed = abs(omega_rad_s)
        if speed > 0.0:
            v_power = lim.brake_power_max_w * b.coil_resistance_ohm / (b.torque_per_amp * speed)
            if v > v_power:
                v = v_power
                flags |= BRAKE_POWER
        if self.temperature_c >= lim.brake_temperature_max_c and v > 0.0:
            v = 0.0
            flags |= BRAKE_TEMPERATURE
        self._heat(v, speed)
        if flags:
            for bit, name in NAMES.items():
                if flags & bit:
                    self.counts[name] += 1
            if flags & (MOTOR_VOLTAGE | MOTOR_CURRENT | SPEED):
                notes.append(f"motor command {motor_v:.3f} V clamped to {u:.3f} V")
            if flags & (BRAKE_POWER | BRAKE_TEMPERATURE):
                notes.append(f"brake coil command {brake_coil_v:.3f} V clamped to {v:.3f} V")
            names = ", ".join(f"{NAMES[bit]} = {getattr(lim, NAMES[bit]):g}" for bit in NAMES if flags & bit)
            return Clamped(u, v, flags, f"{'; '.join(notes)} (limits: {names})")
        return Clamped(u, v, 0, None)

    def _heat(self, coil_v: float, speed_rad_s: float) -> None:
        lim, b = self.limits, self.brake
        power = b.torque_per_amp * coil_v / b.coil_resistance_ohm * speed_rad_s + coil_v**2 / b.coil_resistance_ohm
        loss = (self.temperature_c - lim.ambient_c) / lim.brake_thermal_resistance_k_per_w
        self.temperature_c += self.period_s * (power - loss) / lim.brake_heat_capacity_j_per_k
