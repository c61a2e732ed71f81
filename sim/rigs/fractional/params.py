"""The fractional-horsepower rig's parameters, and their packing for the kernel."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...daq import DaqParams
from ...encoder import EncoderParams
from ...loadcell import CalibrationArm, LoadCellParams
from ...motor import MotorParams, discretise, discretise_stuck
from ...settings.declared import Declared
from ...tachometer import TachParams
from .brake import MODES, N_PLAYS, BrakeParams

VELOCITY_SOURCES = ("tach", "encoder", "ideal")
V_TACH, V_ENCODER, V_IDEAL = range(3)
MAX_VELOCITY_WINDOW = 64

R_DT = 0
R_VOLT_TO_NM = 1
R_AMP_LIMIT = 2
R_DAQ_BITS = 3
R_DAQ_ON = 4
R_DAC_RANGE = 5
R_TACH_RANGE = 6
R_LC_RANGE = 7
R_ENC_RES = 8
R_ENC_ON = 9
R_TACH_POLE = 10
R_TACH_NOISE = 11
R_TACH_GAIN = 12
R_VEL_SOURCE = 13
R_VEL_WINDOW = 14
R_LC_FORCE_PER_RAD = 15
R_LC_GAIN = 16
R_LC_NOISE = 17
R_LC_ARM = 18
R_BRAKE_MODE = 19
R_BRAKE_K = 20
R_COIL_R = 21
R_COIL_POLE = 22
R_COIL_LIMIT = 23
R_PI_N = 24  # plays the brake's hysteresis uses: 0 without hysteresis, else N_PLAYS
R_STICK_BAND = 25
R_KT = 26
R_DAMPING = 27
R_DELAY = 28
R_AD = 29  # 4×4 free-shaft transition, row-major
R_BD = R_AD + 16  # 4×2
R_AS = R_BD + 8  # 2×2 held-shaft transition
R_BS = R_AS + 4  # 2×1
R_ALC = R_BS + 2  # 2×2 load-cell transition
R_BLC = R_ALC + 4  # 2×1
R_CAL_TORQUE = R_BLC + 2  # m g L of the dead weights on the housing, N·m
R_LC_SCALE = R_CAL_TORQUE + 1  # true over nominal conditioner gain, 1 + gain_error
R_LC_OFFSET = R_LC_SCALE + 1
R_LC_NONLIN = R_LC_OFFSET + 1  # bow at half scale, as a fraction of full scale
R_LC_HYST = R_LC_NONLIN + 1  # width of the hysteresis band, N
R_LC_FULL = R_LC_HYST + 1
R_PI = R_LC_FULL + 1  # the brake's a₀, then N_PLAYS radii (A), then their weights
R_COIL_R_HOT = R_PI + 1 + 2 * N_PLAYS  # the coil's resistance at its temperature
RIG_LEN = R_COIL_R_HOT + 1


@dataclass(frozen=True)
class FractionalRigParams(Declared):
    """Everything physical about one fractional-horsepower rig (SI units)."""

    motor: MotorParams = MotorParams()
    brake: BrakeParams = BrakeParams()
    loadcell: LoadCellParams = LoadCellParams()
    encoder: EncoderParams = EncoderParams()
    tach: TachParams = TachParams()
    daq: DaqParams = DaqParams()
    calibration: CalibrationArm = CalibrationArm()
    sample_period_s: float = 1.0e-3
    computation_delay: bool = False
    velocity_source: str = "tach"
    velocity_window: int = 10

    def pack(self) -> np.ndarray:
        dt = self.sample_period_s
        m, b, lc = self.motor, self.brake, self.loadcell
        row = np.zeros(RIG_LEN)
        row[R_DT] = dt
        row[R_VOLT_TO_NM] = m.volt_to_nm
        row[R_AMP_LIMIT] = m.amplifier_limit_v
        row[R_DAQ_BITS] = self.daq.bits
        row[R_DAQ_ON] = float(self.daq.enabled)
        row[R_DAC_RANGE] = self.daq.dac_range_v
        row[R_TACH_RANGE] = self.daq.tach_range_v
        row[R_LC_RANGE] = self.daq.loadcell_range_v
        row[R_ENC_RES] = self.encoder.resolution_rad
        row[R_ENC_ON] = float(self.encoder.enabled)
        row[R_TACH_POLE] = self.tach.pole(dt)
        row[R_TACH_NOISE] = self.tach.noise_rad_per_s
        row[R_TACH_GAIN] = self.tach.gain_v_per_rad_s
        row[R_VEL_SOURCE] = VELOCITY_SOURCES.index(self.velocity_source)
        row[R_VEL_WINDOW] = self.velocity_window
        row[R_LC_FORCE_PER_RAD] = lc.force_per_rad
        row[R_LC_GAIN] = lc.conditioner_v_per_n
        row[R_LC_NOISE] = lc.noise_n
        row[R_LC_ARM] = lc.arm_m
        row[R_BRAKE_MODE] = MODES.index(b.mode)
        row[R_BRAKE_K] = b.torque_per_amp
        row[R_COIL_R] = b.coil_resistance_ohm
        row[R_COIL_R_HOT] = b.coil_resistance_hot_ohm
        row[R_COIL_POLE] = b.coil_pole(dt)
        row[R_COIL_LIMIT] = b.coil_limit_v
        weights = b.play_weights()
        row[R_PI_N] = N_PLAYS if b.hysteresis_fraction > 0.0 else 0
        row[R_PI] = weights[0]
        row[R_PI + 1:R_PI + 1 + N_PLAYS] = b.play_radii_a()
        row[R_PI + 1 + N_PLAYS:R_PI + 1 + 2 * N_PLAYS] = weights[1:]
        row[R_STICK_BAND] = b.stick_band_rad_s
        row[R_KT] = m.torque_const_nm_per_a
        extra_drag, extra_inertia = b.beyond_identified()
        row[R_DAMPING] = m.viscous_nm_s_per_rad + extra_drag
        row[R_DELAY] = float(self.computation_delay)
        ad, bd = discretise(*m.state_space(extra_drag, extra_inertia), dt)
        as_, bs = discretise_stuck(m, dt)
        alc, blc = lc.discretised(dt)
        row[R_AD:R_AD + 16] = ad.ravel()
        row[R_BD:R_BD + 8] = bd.ravel()
        row[R_AS:R_AS + 4] = as_.ravel()
        row[R_BS:R_BS + 2] = bs.ravel()
        row[R_ALC:R_ALC + 4] = alc.ravel()
        row[R_BLC:R_BLC + 2] = blc.ravel()
        row[R_CAL_TORQUE] = self.calibration.torque_nm
        row[R_LC_SCALE] = 1.0 + lc.gain_error
        row[R_LC_OFFSET] = lc.offset_v
        row[R_LC_NONLIN] = lc.nonlinearity
        row[R_LC_HYST] = lc.hysteresis * lc.full_scale_n
        row[R_LC_FULL] = lc.full_scale_n
        return row
