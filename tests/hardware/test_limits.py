"""Each safety limit clamps the command it would be broken by, and says which, by how much."""

from __future__ import annotations

import pytest

from hardware.limits import (
    BRAKE_POWER,
    BRAKE_TEMPERATURE,
    MOTOR_CURRENT,
    MOTOR_VOLTAGE,
    SPEED,
    LimitGuard,
    SafetyLimits,
)
from sim.motor import MotorParams
from sim.rigs.fractional.brake import BrakeParams

MOTOR, BRAKE = MotorParams(), BrakeParams()


def guard(**limits) -> LimitGuard:
    return LimitGuard(SafetyLimits(**limits), MOTOR, BRAKE, 1e-3)


def test_inside_every_limit_nothing_changes():
    out = guard().clamp(4.0, 6.0, 3.0)
    assert (out.motor_v, out.brake_coil_v, out.flags, out.message) == (4.0, 6.0, 0, None)


def test_motor_voltage():
    out = guard(motor_voltage_max_v=5.0).clamp(-7.5, 0.0, 0.0)
    assert out.motor_v == -5.0 and out.flags == MOTOR_VOLTAGE
    assert out.message == "motor command -7.500 V clamped to -5.000 V (limits: motor_voltage_max_v = 5)"


def test_motor_current_from_the_command_and_the_back_emf():
    # At rest, 1 A through 2 Ω is 2 V; turning at 10 rad/s the back-EMF 0.05·10 = 0.5 V adds to it.
    assert guard(motor_current_max_a=1.0).clamp(8.0, 0.0, 0.0).motor_v == pytest.approx(2.0)
    out = guard(motor_current_max_a=1.0).clamp(8.0, 0.0, 10.0)
    assert out.motor_v == pytest.approx(2.5) and out.flags == MOTOR_CURRENT


def test_speed_holds_the_volts_of_a_steady_speed_below_the_limit_and_lets_braking_through():
    g = guard(speed_max_rad_s=10.0)
    out = g.clamp(9.0, 0.0, 9.0)  # past 80 % of the limit: at most 0.97·10/1.52 V
    assert out.motor_v == pytest.approx(0.97 * 10.0 / MOTOR.gain_rad_s_per_v) and out.flags == SPEED
    assert g.clamp(-9.0, 0.0, 9.0).flags == 0  # slowing down is never clamped
    assert g.clamp(9.0, 0.0, 5.0).flags == 0  # well below the limit


def test_brake_power_limits_the_coil_voltage_by_the_speed():
    # T = k_b V / R; P = T ω ≤ 5 W at 20 rad/s → V ≤ 5·95/(3.95·20)
    out = guard(brake_power_max_w=5.0).clamp(0.0, 24.0, 20.0)
    assert out.brake_coil_v == pytest.approx(5.0 * BRAKE.coil_resistance_ohm / (BRAKE.torque_per_amp * 20.0))
    assert out.flags == BRAKE_POWER and "brake coil command 24.000 V clamped to" in out.message


def test_brake_temperature_from_the_heat_it_took_releases_the_brake_when_hot():
    g = guard(brake_temperature_max_c=30.0, brake_heat_capacity_j_per_k=1.0)
    flags = 0
    for _ in range(20_000):  # 20 s of a 24 V coil: 6 W into 1 J/K, the housing passes 30 °C
        flags |= g.clamp(0.0, 24.0, 0.0).flags
    assert flags & BRAKE_TEMPERATURE and g.temperature_c >= 29.0
    assert g.counts["brake_temperature_max_c"] > 0


def test_limits_must_be_positive():
    with pytest.raises(ValueError, match="limits.speed_max_rad_s"):
        SafetyLimits(speed_max_rad_s=0.0)
