"""Parameters of the dynamic dynamometer (paper 000) and their packing for the kernel.

Two separately excited DC machines — the drive under test and the load
machine the LV controller drives — on one rigid shaft through a torque
transducer, a 10-bit absolute encoder and a 100 µs control period.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ...errors import SettingError
from ...motor import discretise
from ...settings.declared import Declared

SPEED_SOURCES = ("ideal", "encoder")
S_IDEAL, S_ENCODER = range(len(SPEED_SOURCES))

R_DT = 0
R_KT_D = 1
R_KT_L = 2
R_POLE_D = 3  # e^(−R·dt/L): the armature's one-period decay, for the current controller
R_GAIN_D = 4  # (1 − pole)/R: amperes gained per volt held for one period
R_POLE_L = 5
R_GAIN_L = 6
R_LIM_D = 7
R_LIM_L = 8
R_VBUS_D = 9
R_VBUS_L = 10
R_J = 11
R_F = 12
R_J_DRIVE = 13
R_F_DRIVE = 14
R_TR_RANGE = 15
R_TR_NOISE = 16
R_TR_BITS = 17
R_TR_ON = 18
R_ENC_RES = 19
R_SOURCE = 20
R_RES_D = 21
R_IND_D = 22
R_OBS = 23  # 3 observer gains
R_AD = R_OBS + 3  # 4×4 transition of [i_d, i_l, ω, θ], row-major
R_BD = R_AD + 16  # 4×2 input matrix of [v_d, v_l]
RIG_LEN = R_BD + 8


@dataclass(frozen=True)
class DCMachineParams(Declared):
    """A separately excited DC machine under a current controller.

    The paper's machines: R_a 0.1 Ω, L_a 1 mH, flux 1.35 Wb with 2 pole
    pairs, which the paper's armature model turns into a torque (and
    back-EMF) constant of 1.35 N·m/A. Inertia and friction are the rotor's
    share of the shaft.
    """

    resistance_ohm: float = 0.1
    inductance_h: float = 1.0e-3
    torque_const_nm_per_a: float = 1.35
    current_limit_a: float = 15.0
    #: What the chopper can put across the armature, either polarity. The
    #: paper's 15 kW, 3000 rpm machine needs ≈ 425 V of back-EMF at speed.
    bus_voltage_v: float = 450.0
    inertia_kg_m2: float = 0.1
    friction_nm_s_per_rad: float = 0.001

    @property
    def torque_limit_nm(self) -> float:
        return self.torque_const_nm_per_a * self.current_limit_a

    def current_loop(self, dt_s: float) -> tuple[float, float]:
        """(pole, gain) of the armature over one period with ω held."""
        pole = math.exp(-self.resistance_ohm * dt_s / self.inductance_h)
        return pole, (1.0 - pole) / self.resistance_ohm


@dataclass(frozen=True)
class TorqueTransducerParams(Declared):
    """The shaft torque transducer (Vibrometer, 100 N·m) and its converter."""

    range_nm: float = 100.0
    noise_nm: float = 0.0
    quantised: bool = False
    bits: int = 12


def _drive() -> DCMachineParams:
    return DCMachineParams(current_limit_a=15.0, inertia_kg_m2=0.1, friction_nm_s_per_rad=0.001)


def _load() -> DCMachineParams:
    return DCMachineParams(current_limit_a=40.0, inertia_kg_m2=0.3, friction_nm_s_per_rad=0.0015)


@dataclass(frozen=True)
class DynamicRigParams(Declared):
    """The whole dynamometer (Table I of paper 000). The shaft is rigid, so
    the two rotors' inertias and frictions simply add."""

    drive: DCMachineParams = field(default_factory=_drive)
    load: DCMachineParams = field(default_factory=_load)
    transducer: TorqueTransducerParams = field(default_factory=TorqueTransducerParams)
    #: The 10-bit grey-code absolute encoder: 1024 counts a revolution, no quadrature.
    encoder_counts_per_rev: int = 1024
    sample_period_s: float = 1.0e-4
    #: ``ideal``: the controller sees the true angle, speed and acceleration
    #: (the paper's assumption); ``encoder``: an observer estimates them
    #: from the quantised encoder angle and the machines' measured currents.
    speed_source: str = "ideal"
    observer_bandwidth_rad_s: float = 10.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.observer_bandwidth_rad_s * self.sample_period_s > 0.5:
            raise SettingError(self.path_of("observer_bandwidth_rad_s"),
                               "must be below 0.5/sample_period: the observer's poles would leave the unit circle")

    @property
    def inertia_kg_m2(self) -> float:
        return self.drive.inertia_kg_m2 + self.load.inertia_kg_m2

    @property
    def friction_nm_s_per_rad(self) -> float:
        return self.drive.friction_nm_s_per_rad + self.load.friction_nm_s_per_rad

    @property
    def encoder_resolution_rad(self) -> float:
        return 2.0 * math.pi / self.encoder_counts_per_rev

    def state_space(self) -> tuple[np.ndarray, np.ndarray]:
        """Continuous (A, B) of ``[i_d, i_l, ω, θ]`` driven by ``[v_d, v_l]``."""
        d, m = self.drive, self.load
        j, f = self.inertia_kg_m2, self.friction_nm_s_per_rad
        a = np.array([
            [-d.resistance_ohm / d.inductance_h, 0.0, -d.torque_const_nm_per_a / d.inductance_h, 0.0],
            [0.0, -m.resistance_ohm / m.inductance_h, -m.torque_const_nm_per_a / m.inductance_h, 0.0],
            [d.torque_const_nm_per_a / j, m.torque_const_nm_per_a / j, -f / j, 0.0],
            [0.0, 0.0, 1.0, 0.0],
        ])
        b = np.array([[1.0 / d.inductance_h, 0.0], [0.0, 1.0 / m.inductance_h], [0.0, 0.0], [0.0, 0.0]])
        return a, b

    def observer_gains(self) -> np.ndarray:
        """Gains of the (angle, speed, acceleration-bias) observer.

        Ackermann on the predict-after-correct form: the estimation error
        obeys e⁺ = F(I − L H) e, whose three poles are put at
        e^(−bandwidth·dt).
        """
        dt = self.sample_period_s
        f = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        h = np.array([[1.0, 0.0, 0.0]])
        z = math.exp(-self.observer_bandwidth_rad_s * dt)
        c = np.poly([z, z, z])
        phi = c[0] * f @ f @ f + c[1] * f @ f + c[2] * f + c[3] * np.eye(3)
        obs = np.vstack([h, h @ f, h @ f @ f])
        l_pred = phi @ np.linalg.solve(obs, np.array([0.0, 0.0, 1.0]))
        return np.linalg.solve(f, l_pred)

    def pack(self) -> np.ndarray:
        dt = self.sample_period_s
        d, m, tr = self.drive, self.load, self.transducer
        row = np.zeros(RIG_LEN)
        row[R_DT] = dt
        row[R_KT_D] = d.torque_const_nm_per_a
        row[R_KT_L] = m.torque_const_nm_per_a
        row[R_POLE_D], row[R_GAIN_D] = d.current_loop(dt)
        row[R_POLE_L], row[R_GAIN_L] = m.current_loop(dt)
        row[R_LIM_D] = d.current_limit_a
        row[R_LIM_L] = m.current_limit_a
        row[R_VBUS_D] = d.bus_voltage_v
        row[R_VBUS_L] = m.bus_voltage_v
        row[R_J] = self.inertia_kg_m2
        row[R_F] = self.friction_nm_s_per_rad
        row[R_J_DRIVE] = d.inertia_kg_m2
        row[R_F_DRIVE] = d.friction_nm_s_per_rad
        row[R_TR_RANGE] = tr.range_nm
        row[R_TR_NOISE] = tr.noise_nm
        row[R_TR_BITS] = tr.bits
        row[R_TR_ON] = float(tr.quantised)
        row[R_ENC_RES] = self.encoder_resolution_rad
        row[R_SOURCE] = SPEED_SOURCES.index(self.speed_source)
        row[R_RES_D] = d.resistance_ohm
        row[R_IND_D] = d.inductance_h
        row[R_OBS:R_OBS + 3] = self.observer_gains()
        ad, bd = discretise(*self.state_space(), dt)
        row[R_AD:R_AD + 16] = ad.ravel()
        row[R_BD:R_BD + 8] = bd.ravel()
        return row
