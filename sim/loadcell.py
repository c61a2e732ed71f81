"""The brake housing on its load cell (MDB-10): a mass on a spring, with or
without the damper cylinder. The housing feels the brake's reaction torque;
the cell reports the spring force ``F = k r φ``.

The cell and its conditioner are not ideal, which is what a calibration lab
is about: the output is ``v = g (1 + gain_error) (play(F) + bow(F)) +
offset_v`` where ``play`` is a hysteresis band ``hysteresis`` × full scale
wide and ``bow`` a terminal-line nonlinearity, zero at 0 and at full scale
and ``nonlinearity`` × full scale at half scale. The ``loadcell_force``
column is that voltage read back through the *nominal* gain ``g``: what an
uncalibrated display shows. All four default to zero, an ideal cell.

A :class:`CalibrationArm` on the housing carries dead weights: a mass ``m``
hung ``L`` from the shaft's axis adds ``m g L`` to the housing's torque
balance, ``J_h φ'' + c φ' + k r² φ = T_brake + m g L``, so the settled cell
reads ``F = m g L / r`` through its gain error, offset, bow and hysteresis:
what a calibration against known weights finds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .motor import discretise
from .settings.declared import Declared

#: Standard gravity (m/s², CGPM 1901): the g of every dead weight.
STANDARD_GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class CalibrationArm(Declared):
    """Dead weights on the brake housing: ``mass_kg`` hung ``arm_m`` from the shaft's axis.

    The weights pull the housing the way a brake resisting forward rotation
    does, so a hung mass reads positive; they act on the housing only, never
    on the shaft.
    """

    #: Past the cell's own arm (0.1 m), so the weights hang clear of the cell and its post.
    arm_m: float = 0.15
    mass_kg: float = 0.0

    @property
    def torque_nm(self) -> float:
        """m g L on the housing."""
        return self.mass_kg * STANDARD_GRAVITY_M_S2 * self.arm_m


@dataclass(frozen=True)
class LoadCellParams(Declared):
    arm_m: float = 0.1
    housing_inertia_kg_m2: float = 2.0e-3
    natural_frequency_hz: float = 100.0
    damper: bool = True
    damping_ratio_with_damper: float = 0.5
    damping_ratio_without_damper: float = 0.05
    full_scale_n: float = 44.5
    conditioner_v_per_n: float = 0.1
    noise_n: float = 0.02
    gain_error: float = 0.0
    offset_v: float = 0.0
    nonlinearity: float = 0.0
    hysteresis: float = 0.0

    def true_output_v(self, force_n: float, play_n: float | None = None) -> float:
        """The conditioner's noise-free volts for a force (its play state at ``play_n``, else at ``force_n``)."""
        f = force_n if play_n is None else play_n
        return self.conditioner_v_per_n * (1.0 + self.gain_error) * (f + self.bow_n(force_n)) + self.offset_v

    def bow_n(self, force_n: float) -> float:
        fs = self.full_scale_n
        return 4.0 * self.nonlinearity * force_n * (1.0 - abs(force_n) / fs)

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
