"""Loads the brake applies to the motor, in motor-volt equivalents.

The paper states every disturbance in volts at the motor's input: a load of
``d`` volts is the torque ``d·k/R`` (:attr:`MotorParams.volt_to_nm`). The
rig's emulation computes the load, as the real rig's software does, from
*measured* position and velocity, then realises it with the brake.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..._jit import kernel
from ...scalar import sign
from ...settings.declared import Declared
from ...waveforms import Waveform

FRICTION_KINDS = ("none", "paper", "coulomb_viscous", "stribeck")
F_NONE, F_PAPER, F_COULOMB_VISCOUS, F_STRIBECK = range(len(FRICTION_KINDS))

L_FRIC_KIND = 0
L_FRIC_A = 1
L_FRIC_B = 2
L_FRIC_C = 3
L_FRIC_VS = 4
L_SP_OFFSET = 5
L_SP_AMP = 6
L_SP_FREQ = 7
L_SP_PHASE = 8
L_PEND_GAIN = 9
L_PEND_OFFSET = 10
LOAD_LEN = 11


@dataclass(frozen=True)
class Friction(Declared):
    """Velocity friction ``f(v)`` in volts.

    ``paper`` is eq. 11 of paper 001, ``a(2 + e^(−b|v|) + c|v|) sgn v``;
    ``coulomb_viscous`` is ``a sgn v + c v``; ``stribeck`` is
    ``(a + (b − a) e^(−(v/v_s)²)) sgn v + c v`` (a Coulomb, b static level).
    """

    kind: str = "none"
    a: float = 0.0
    b: float = 0.0
    c: float = 0.0
    stribeck_velocity_rad_s: float = 0.1

    def __call__(self, v: np.ndarray | float) -> np.ndarray:
        row = LoadSpec(friction=self).pack()
        return np.array([friction(row, float(x)) for x in np.atleast_1d(v)])


@dataclass(frozen=True)
class StatePeriodic(Declared):
    """``a(x) sgn v`` with ``a(x) = offset + amplitude sin(frequency·x + phase)``."""

    offset: float = 0.0
    amplitude: float = 0.0
    frequency_per_rad: float = 1.0
    phase_rad: float = 0.0


@dataclass(frozen=True)
class Pendulum(Declared):
    """Gravity of an emulated pendulum, ``gain · sin(θ + offset)`` volts."""

    gain_v: float = 0.0
    offset_rad: float = 0.0


@dataclass(frozen=True)
class LoadSpec:
    """Everything the brake is asked to apply: a time profile plus state terms."""

    profile: Waveform = Waveform.constant(0.0)
    friction: Friction = Friction()
    state_periodic: StatePeriodic = StatePeriodic()
    pendulum: Pendulum = Pendulum()

    def pack(self) -> np.ndarray:
        row = np.zeros(LOAD_LEN)
        f, sp, p = self.friction, self.state_periodic, self.pendulum
        row[L_FRIC_KIND] = FRICTION_KINDS.index(f.kind)
        row[L_FRIC_A], row[L_FRIC_B], row[L_FRIC_C] = f.a, f.b, f.c
        row[L_FRIC_VS] = f.stribeck_velocity_rad_s
        row[L_SP_OFFSET], row[L_SP_AMP] = sp.offset, sp.amplitude
        row[L_SP_FREQ], row[L_SP_PHASE] = sp.frequency_per_rad, sp.phase_rad
        row[L_PEND_GAIN], row[L_PEND_OFFSET] = p.gain_v, p.offset_rad
        return row


@kernel
def friction(row, v):
    kind = int(row[L_FRIC_KIND])
    if kind == F_NONE:
        return 0.0
    a, b, c = row[L_FRIC_A], row[L_FRIC_B], row[L_FRIC_C]
    av = abs(v)
    if kind == F_PAPER:
        return a * (2.0 + math.exp(-b * av) + c * av) * sign(v)
    if kind == F_COULOMB_VISCOUS:
        return a * sign(v) + c * v
    x = v / row[L_FRIC_VS]
    return (a + (b - a) * math.exp(-x * x)) * sign(v) + c * v


@kernel
def state_load(row, x, v):
    """The position-dependent terms: ``a(x) sgn v`` plus pendulum gravity."""
    a = row[L_SP_OFFSET] + row[L_SP_AMP] * math.sin(row[L_SP_FREQ] * x + row[L_SP_PHASE])
    return a * sign(v) + row[L_PEND_GAIN] * math.sin(x + row[L_PEND_OFFSET])
