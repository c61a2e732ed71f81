"""Every setting of the fractional-horsepower rig (paper 001), declared once.

Paths follow sim's nesting: ``rig.*`` is :class:`FractionalRigParams`
(``rig.motor.*`` its :class:`MotorParams`, …), ``controller.*`` the
:class:`ControllerSpec`, ``reference.*`` the reference signal and
``load.*`` the :class:`LoadSpec` the brake applies. Defaults are read from
those dataclasses, so each is written in one place.
"""

from __future__ import annotations

from collections.abc import Mapping

from ...controllers import ACFCParams, AFCParams, ControllerSpec, PIDParams, RCParams, SMCParams, SPALCParams
from ...daq import DaqParams
from ...encoder import EncoderParams
from ...errors import under
from ...loadcell import STANDARD_GRAVITY_M_S2, CalibrationArm, LoadCellParams
from ...motor import MotorParams
from ...settings import LoopUnit, Setting, SettingSet, Value, When
from ...settings.declared import build, declare
from ...settings.waveform import SignalDefaults, check_signal, signal, signal_settings
from ...tachometer import TachParams
from .batch import SessionConfig
from .brake import BrakeParams
from .loads import Friction, LoadSpec
from .params import MAX_VELOCITY_WINDOW, FractionalRigParams

_M, _B, _LC, _ENC, _T, _D = MotorParams(), BrakeParams(), LoadCellParams(), EncoderParams(), TachParams(), DaqParams()
_CAL, _RIG, _SPEC = CalibrationArm(), FractionalRigParams(), ControllerSpec()
_PID, _AFC, _RC, _ACFC, _SP, _SMC = PIDParams(), AFCParams(), RCParams(), ACFCParams(), SPALCParams(), SMCParams()
_F = Friction()

KINDS = (("open_loop", "Open loop (u = reference, V)"), ("pid", "PID"),
         ("afc", "PID + adaptive feedforward (AFC)"), ("rc", "PID + repetitive (RC)"),
         ("acfc", "PD + adaptive friction compensation (ACFC)"), ("spalc", "Spatial learning (SPALC)"),
         ("smc", "Sliding mode (SMC)"))
PID_FAMILY = ("pid", "afc", "rc", "acfc")
#: Volts the amplifier can be asked for, either polarity (its supply).
V_MAX = 24.0


def _kind(*kinds: str) -> When:
    return When("controller.kind", kinds)


def _f(path: str, default: float, label: str, description: str, unit: str, lo: float, hi: float,
       slider: tuple[float, float] | None = None, *, open_lo: bool = False, open_hi: bool = False,
       when: tuple[When, ...] = (), step: float | None = None) -> Setting:
    return Setting(path, "float", default, label, description, unit, lo, hi, open_lo, open_hi, slider, step,
                   when=when)


def _positive(path: str, default: float, label: str, description: str, unit: str, hi: float,
              slider: tuple[float, float] | None = None, when: tuple[When, ...] = ()) -> Setting:
    return _f(path, default, label, description, unit, 0.0, hi, slider, open_lo=True, when=when)


RIG = (
    _f("rig.sample_period_s", _RIG.sample_period_s, "Control period", "Zero-order hold: the controller reads "
       "the sensors and updates the DAC once a period.", "s", 1e-5, 0.5, (1e-4, 2e-2)),
    Setting("rig.computation_delay", "bool", _RIG.computation_delay, "One sample of computation delay",
            "The new output is applied one period late, as a slow computer would."),
    Setting("rig.velocity_source", "choice", _RIG.velocity_source, "Velocity measured by",
            "What the controller uses as the shaft's velocity.",
            choices=(("tach", "Tachometer"), ("encoder", "Encoder difference"), ("ideal", "Ideal (true ω)"))),
    Setting("rig.velocity_window", "int", _RIG.velocity_window, "Difference window", "Encoder velocity: the "
            "angle difference over this many samples.", "samples", 1, MAX_VELOCITY_WINDOW, slider=(1, 32),
            step=1, when=(When("rig.velocity_source", ("encoder",)),)),
    _positive("rig.motor.gain_rad_s_per_v", _M.gain_rad_s_per_v, "Motor gain K",
              "DC gain of the velocity plant K/(τs+1).", "(rad/s)/V", 100.0, (0.5, 3.0)),
    _positive("rig.motor.time_constant_s", _M.time_constant_s, "Motor time constant τ",
              "Mechanical time constant of the velocity plant.", "s", 100.0, (0.1, 5.0)),
    _positive("rig.motor.resistance_ohm", _M.resistance_ohm, "Armature resistance", "Armature resistance R.",
              "Ω", 1000.0, (0.5, 10.0)),
    _positive("rig.motor.inductance_h", _M.inductance_h, "Armature inductance", "Armature inductance L.", "H",
              10.0, (1e-4, 1e-2)),
    _positive("rig.motor.torque_const_nm_per_a", _M.torque_const_nm_per_a, "Torque constant",
              "Motor torque (and back-EMF) constant k.", "N·m/A", 10.0, (0.01, 0.2)),
    _positive("rig.motor.amplifier_lag_s", _M.amplifier_lag_s, "Amplifier lag",
              "First-order lag of the motor amplifier (unmodelled dynamics).", "s", 1.0, (1e-5, 1e-2)),
    _positive("rig.motor.amplifier_limit_v", _M.amplifier_limit_v, "Amplifier limit",
              "The most the amplifier puts across the motor, either polarity.", "V", 1000.0, (1.0, 24.0)),
    Setting("rig.brake.mode", "choice", _B.mode, "Brake", "emulated: a signed load that can also drive; "
            "physical: the hysteresis brake, which only resists motion (coil lag, hysteresis band).",
            choices=(("emulated", "Emulated (signed load, can drive)"),
                     ("physical", "Physical (only resists motion)"))),
    _positive("rig.brake.rated_torque_nm", _B.rated_torque_nm, "Brake rated torque",
              "Torque at the rated coil current.", "N·m", 100.0, (0.1, 5.0)),
    _positive("rig.brake.rated_current_a", _B.rated_current_a, "Brake rated current",
              "Coil current giving the rated torque (torque constant = torque / current).", "A", 10.0, (0.05, 1.0)),
    _positive("rig.brake.coil_resistance_ohm", _B.coil_resistance_ohm, "Brake coil resistance",
              "Resistance of the brake's coil.", "Ω", 1.0e4, (10.0, 500.0)),
    _positive("rig.brake.coil_time_constant_s", _B.coil_time_constant_s, "Brake coil lag",
              "Time constant L/R of the coil current. No datasheet gives it: 20 ms is a default (plausible "
              "5–50 ms), to be measured on a real rig (the current's step response).", "s", 10.0, (1e-3, 0.2)),
    _positive("rig.brake.coil_limit_v", _B.coil_limit_v, "Brake coil limit", "The most the brake amplifier "
              "puts across the coil.", "V", 1000.0, (5.0, 48.0)),
    _f("rig.brake.coil_temperature_c", _B.coil_temperature_c, "Brake coil temperature", "The coil's "
       "temperature. Its resistance (rated at 25 °C) rises 0.39 %/K (copper), so under the rig's voltage drive a "
       "warm coil draws less current and the brake gives less torque than asked.", "°C", -50.0, 200.0,
       (0.0, 120.0)),
    _f("rig.brake.hysteresis_fraction", _B.hysteresis_fraction, "Brake hysteresis",
       "Width of the major hysteresis loop (falling minus rising branch after a full swing), as a fraction of "
       "the rated torque; a full swing leaves half of it as residual torque. No datasheet gives it: 5 % is a "
       "default, to be measured on a real rig (torque up and down a current sweep).", "", 0.0, 1.0, (0.0, 0.2),
       open_hi=True),
    _f("rig.brake.hysteresis_current_fraction", _B.hysteresis_current_fraction, "Brake hysteresis reach",
       "Largest radius of the hysteresis model's plays, as a fraction of the rated current: an excursion "
       "smaller than about twice this leaves a loop narrower than the major one. A default, to be measured on a "
       "real rig (residual torque after excursions of growing peak).", "", 0.0, 1.0, (0.02, 0.9),
       open_lo=True, open_hi=True),
    _f("rig.brake.drag_nm_at_1000rpm", _B.drag_nm_at_1000rpm, "Brake drag", "Drag torque at 1000 rpm with the "
       "coil off.", "N·m", 0.0, 10.0, (0.0, 0.05)),
    _f("rig.brake.rotor_inertia_kg_m2", _B.rotor_inertia_kg_m2, "Brake rotor inertia",
       "Inertia of the brake's rotor on the shaft.", "kg·m²", 0.0, 1.0, (0.0, 1e-3)),
    _positive("rig.brake.stick_band_rad_s", _B.stick_band_rad_s, "Brake stick band",
              "Below this speed the brake holds the shaft (Karnopp).", "rad/s", 10.0, (1e-4, 1e-2)),
    _positive("rig.loadcell.arm_m", _LC.arm_m, "Moment arm", "Distance from the shaft to the load cell.", "m",
              10.0, (0.02, 0.5)),
    _positive("rig.loadcell.housing_inertia_kg_m2", _LC.housing_inertia_kg_m2, "Housing inertia",
              "Inertia of the brake housing the load cell holds.", "kg·m²", 10.0, (1e-4, 1e-2)),
    _positive("rig.loadcell.natural_frequency_hz", _LC.natural_frequency_hz, "Load-cell natural frequency",
              "The housing on the cell's stiffness, undamped.", "Hz", 1.0e5, (10.0, 500.0)),
    Setting("rig.loadcell.damper", "bool", _LC.damper, "Damper fitted",
            "A damper across the load cell (damping ratio below)."),
    _positive("rig.loadcell.damping_ratio_with_damper", _LC.damping_ratio_with_damper, "Damping with damper",
              "Damping ratio ζ of the housing with the damper.", "", 10.0, (0.05, 2.0)),
    _positive("rig.loadcell.damping_ratio_without_damper", _LC.damping_ratio_without_damper,
              "Damping without damper", "Damping ratio ζ of the bare housing.", "", 10.0, (0.005, 0.5)),
    _positive("rig.loadcell.full_scale_n", _LC.full_scale_n, "Load-cell full scale",
              "Rated force of the cell (the MDB-10: 44.5 N).", "N", 1.0e6, (5.0, 500.0)),
    _positive("rig.loadcell.conditioner_v_per_n", _LC.conditioner_v_per_n, "Conditioner gain",
              "Volts out of the signal conditioner per newton on the cell.", "V/N", 1.0e3, (0.01, 1.0)),
    _f("rig.loadcell.noise_n", _LC.noise_n, "Load-cell noise", "Standard deviation of the force noise.", "N",
       0.0, 1.0e3, (0.0, 0.5)),
    _f("rig.loadcell.gain_error", _LC.gain_error, "Load-cell gain error", "The cell and conditioner's true "
       "gain over the nominal one, minus 1: what a calibration finds.", "", -0.5, 0.5, (-0.2, 0.2)),
    _f("rig.loadcell.offset_v", _LC.offset_v, "Load-cell offset", "Volts out of the conditioner with no load "
       "(bridge imbalance).", "V", -5.0, 5.0, (-0.5, 0.5)),
    _f("rig.loadcell.nonlinearity", _LC.nonlinearity, "Load-cell nonlinearity", "Terminal-line nonlinearity: "
       "the bow at half scale, as a fraction of full scale.", "", 0.0, 0.2, (0.0, 0.02), open_hi=True),
    _f("rig.loadcell.hysteresis", _LC.hysteresis, "Load-cell hysteresis", "Width of the cell's hysteresis "
       "band, as a fraction of full scale.", "", 0.0, 0.2, (0.0, 0.02), open_hi=True),
    _positive("rig.calibration.arm_m", _CAL.arm_m, "Calibration arm", "Distance from the shaft's axis to "
              "where the dead weights hang on the brake housing.", "m", 1.0, (0.02, 0.5)),
    _f("rig.calibration.mass_kg", _CAL.mass_kg, "Hung mass", "Dead weight hung on the calibration arm now: "
       f"it loads the housing with m·g·L (g = {STANDARD_GRAVITY_M_S2:g} m/s²), which the load cell reads; "
       "0 takes it off.", "kg", 0.0, 10.0, (0.0, 5.0), step=0.01),
    Setting("rig.encoder.lines", "int", _ENC.lines, "Encoder lines", "Lines per revolution (counted ×4 in "
            "quadrature).", "lines/rev", 1, 1 << 20, slider=(16, 4096), step=1),
    Setting("rig.encoder.quadrature", "int", _ENC.quadrature, "Quadrature", "Counts per line: 1, 2 or 4.",
            "counts/line", 1, 4, step=1),
    Setting("rig.encoder.enabled", "bool", _ENC.enabled, "Quantise the encoder",
            "Off: the controller reads the exact angle."),
    _positive("rig.tach.time_constant_s", _T.time_constant_s, "Tachometer lag", "First-order lag of the "
              "tachometer's filter.", "s", 10.0, (1e-4, 0.1)),
    _f("rig.tach.noise_rad_per_s", _T.noise_rad_per_s, "Tachometer noise", "Standard deviation of the "
       "tachometer's ripple and noise.", "rad/s", 0.0, 1.0e3, (0.0, 0.5)),
    _positive("rig.tach.gain_v_per_rad_s", _T.gain_v_per_rad_s, "Tachometer gain", "Volts per rad/s.",
              "V/(rad/s)", 100.0, (0.05, 2.0)),
    Setting("rig.daq.bits", "int", _D.bits, "DAQ bits", "Resolution of the ADC and DAC.", "bits", 1, 24,
            slider=(4, 16), step=1),
    _positive("rig.daq.dac_range_v", _D.dac_range_v, "DAC range", "The DAC's output range, ± this. The brake's "
              "channel uses only 0…+this (a brake only brakes): one bit fewer, 11 of the 12.", "V",
              1000.0, (1.0, 10.0)),
    _positive("rig.daq.tach_range_v", _D.tach_range_v, "Tachometer ADC range", "Input range of the tachometer's "
              "channel, ± this.", "V", 1000.0, (0.05, 10.0)),
    _positive("rig.daq.loadcell_range_v", _D.loadcell_range_v, "Load-cell ADC range", "Input range of the "
              "load cell's channel, ± this.", "V", 1000.0, (0.05, 10.0)),
    Setting("rig.daq.enabled", "bool", _D.enabled, "Quantise the DAQ",
            "Off: the ADC and DAC pass values exactly (no quantisation, no clipping)."),
)

_PIDS = (_kind(*PID_FAMILY),)
_LIMITED = (_kind("pid", "afc", "rc", "acfc", "spalc", "smc"),)
_SMC_REDUCED = (_kind("smc"), When("controller.smc.law", ("reduced", "boundary_layer")))

CONTROLLER = (
    Setting("controller.kind", "choice", _SPEC.kind, "Law", "The control law.", choices=KINDS),
    Setting("controller.loop", "choice", _SPEC.loop, "Loop", "What the loop controls: the velocity or the angle. "
            "SPALC and SMC always track the angle.",
            choices=(("velocity", "Velocity (rad/s)"), ("position", "Position (rad)")),
            when=(_kind("open_loop", *PID_FAMILY),)),
    _f("controller.pid.kp", _PID.kp, "Kp", "Proportional gain.", "V/({loop})", 0.0, 1.0e3, (0.0, 50.0),
       when=_PIDS),
    _f("controller.pid.ki", _PID.ki, "Ki", "Integral gain.", "V/({loop}·s)", 0.0, 1.0e3, (0.0, 50.0), when=_PIDS),
    _f("controller.pid.kd", _PID.kd, "Kd", "Derivative gain (filtered).", "V·s/({loop})", 0.0, 1.0e3, (0.0, 20.0),
       when=_PIDS),
    _positive("controller.pid.derivative_filter_rad_s", _PID.derivative_filter_rad_s, "D filter N",
              "Corner of the derivative's low-pass filter.", "rad/s", 1.0e6, (1.0, 500.0), when=_PIDS),
    Setting("controller.pid.derivative_on", "choice", _PID.derivative_on, "Derivative on",
            "Differentiate the measurement (no kick on a step) or the error.",
            choices=(("measurement", "Measurement"), ("error", "Error")), when=_PIDS),
    _f("controller.pid.u_min_v", _PID.u_min_v, "Output low limit", "The controller's output never goes below "
       "this (anti-windup holds the integrator).", "V", -V_MAX, V_MAX, (-10.0, 0.0), when=_LIMITED),
    _f("controller.pid.u_max_v", _PID.u_max_v, "Output high limit", "The controller's output never goes above "
       "this.", "V", -V_MAX, V_MAX, (0.0, 10.0), when=_LIMITED),
    _positive("controller.plant_gain", _SPEC.plant_gain, "Model gain K̂", "The controller's nominal model of "
              "the motor's gain (ACFC and SPALC use one).", "(rad/s)/V", 100.0, (0.5, 3.0),
              when=(_kind("acfc", "spalc"),)),
    _positive("controller.plant_time_constant_s", _SPEC.plant_time_constant_s, "Model time constant τ̂",
              "The controller's nominal model of the motor's time constant.", "s", 100.0, (0.1, 5.0),
              when=(_kind("acfc", "spalc"),)),
    _positive("controller.afc.omega_rad_s", _AFC.omega_rad_s, "AFC ω₁", "Frequency of the disturbance AFC "
              "cancels.", "rad/s", 1.0e4, (0.1, 20.0), when=(_kind("afc"),)),
    _f("controller.afc.gain", _AFC.gain, "AFC gain g", "Adaptation gain of θ₁, θ₂.", "1/(V·s)", 0.0, 1.0e4,
       (0.0, 50.0), when=(_kind("afc"),)),
    _positive("controller.rc.period_s", _RC.period_s, "RC period", "The period the repetitive controller "
              "learns (its memory).", "s", 3600.0, (0.1, 60.0), when=(_kind("rc"),)),
    _positive("controller.rc.cutoff_rad_s", _RC.cutoff_rad_s, "RC ωc", "Corner of the robustness filter q(s).",
              "rad/s", 1.0e6, (0.5, 50.0), when=(_kind("rc"),)),
    _positive("controller.rc.gain", _RC.gain, "RC gain", "Learning gain.", "", 100.0, (0.1, 2.0),
              when=(_kind("rc"),)),
    _positive("controller.acfc.k", _ACFC.k, "ACFC k", "Friction observer gain.", "", 1.0e4, (0.5, 50.0),
              when=(_kind("acfc"),)),
    _f("controller.acfc.mu", _ACFC.mu, "ACFC μ", "Friction observer exponent.", "", 1.0, 10.0, (1.0, 3.0),
       when=(_kind("acfc"),)),
    _positive("controller.spalc.alpha", _SP.alpha, "SPALC α", "Error-dynamics pole α.", "1/s", 1.0e4,
              (0.1, 20.0), when=(_kind("spalc"),)),
    _positive("controller.spalc.lam", _SP.lam, "SPALC λ", "Error-dynamics pole λ.", "1/s", 1.0e4, (0.1, 20.0),
              when=(_kind("spalc"),)),
    _f("controller.spalc.gain", _SP.gain, "SPALC gain K", "Learning gain of the disturbance estimate â.",
       "V·s/rad", 0.0, 1.0e4, (0.0, 20.0), when=(_kind("spalc"),)),
    _positive("controller.spalc.trajectory_period_rad", _SP.trajectory_period_rad, "SPALC period",
              "Distance over which the disturbance repeats.", "rad", 1.0e6, (1.0, 100.0), when=(_kind("spalc"),)),
    Setting("controller.smc.law", "choice", _SMC.law, "SMC law", "Which sliding-mode law.",
            choices=(("switching", "1: u = −k sgn(s)"), ("reduced", "2: −kv·ω + kc·cos θ − ks sgn(s)"),
                     ("boundary_layer", "3: as 2, sat(s/φ) for sgn")), when=(_kind("smc"),)),
    _positive("controller.smc.a1", _SMC.a1, "SMC a₁", "Slope of the surface s = ω + a₁ e.", "1/s", 1.0e4,
              (0.1, 10.0), when=(_kind("smc"),)),
    _f("controller.smc.k", _SMC.k, "SMC k", "Switching gain of law 1.", "V", 0.0, 100.0, (0.0, 10.0),
       when=(_kind("smc"), When("controller.smc.law", ("switching",)))),
    _f("controller.smc.kv", _SMC.kv, "SMC kv", "Velocity feedback of laws 2 and 3.", "V·s/rad", -100.0, 100.0,
       (0.0, 1.0), when=_SMC_REDUCED),
    _f("controller.smc.kc", _SMC.kc, "SMC kc", "Gravity compensation of laws 2 and 3.", "V", -100.0, 100.0,
       (0.0, 5.0), when=_SMC_REDUCED),
    _f("controller.smc.ks", _SMC.ks, "SMC ks", "Switching gain of laws 2 and 3.", "V", 0.0, 100.0, (0.0, 10.0),
       when=_SMC_REDUCED),
    _positive("controller.smc.boundary_layer", _SMC.boundary_layer, "SMC φ", "Width of law 3's boundary "
              "layer.", "rad/s", 1.0e4, (0.01, 5.0),
              when=(_kind("smc"), When("controller.smc.law", ("boundary_layer",)))),
)

REFERENCE = signal_settings("reference", "{loop}", "reference",
                            SignalDefaults(kind="step", amplitude=10.0, start_s=0.5, valid_span=1.0e3))

_FRICTION = "load.friction.kind"
LOAD = signal_settings("load.profile", "V", "brake load (motor-volt equivalents: 1 V is k/R N·m)",
                       SignalDefaults(kind="constant", level_span=5.0, valid_span=V_MAX)) + (
    Setting(_FRICTION, "choice", _F.kind, "Friction", "Friction the brake emulates on top of the profile.",
            choices=(("none", "None"), ("paper", "Paper 001, eq. 11: a(2 + e^(−b|v|) + c|v|) sgn v"),
                     ("coulomb_viscous", "Coulomb + viscous: a sgn v + c v"),
                     ("stribeck", "Stribeck: (a + (b − a) e^(−(v/vs)²)) sgn v + c v"))),
    _f("load.friction.a", _F.a, "Coulomb level a", "The friction's Coulomb level.", "V", 0.0, V_MAX, (0.0, 5.0),
       when=(When(_FRICTION, ("paper", "coulomb_viscous", "stribeck")),)),
    _f("load.friction.decay_s_per_rad", 0.0, "Decay b", "Eq. 11's b: how fast the static excess decays with "
       "speed.", "s/rad", 0.0, 1.0e3, (0.0, 10.0), when=(When(_FRICTION, ("paper",)),)),
    _f("load.friction.growth_s_per_rad", 0.0, "Growth c", "Eq. 11's c: how the friction grows with speed.",
       "s/rad", 0.0, 1.0e3, (0.0, 1.0), when=(When(_FRICTION, ("paper",)),)),
    _f("load.friction.static_v", 0.0, "Static level b", "Stribeck: the level at rest.", "V", 0.0, V_MAX,
       (0.0, 5.0), when=(When(_FRICTION, ("stribeck",)),)),
    _f("load.friction.viscous_v_s_per_rad", 0.0, "Viscous c", "The viscous term c·v.", "V·s/rad", 0.0, 100.0,
       (0.0, 1.0), when=(When(_FRICTION, ("coulomb_viscous", "stribeck")),)),
    _positive("load.friction.stribeck_velocity_rad_s", _F.stribeck_velocity_rad_s, "Stribeck speed vs",
              "Speed over which the static level falls to the Coulomb level.", "rad/s", 1.0e3, (0.01, 2.0),
              when=(When(_FRICTION, ("stribeck",)),)),
    _f("load.state_periodic.offset", 0.0, "a(x) offset", "Position-dependent load a(x) sgn v: its constant "
       "part.", "V", -V_MAX, V_MAX, (-5.0, 5.0)),
    _f("load.state_periodic.amplitude", 0.0, "a(x) amplitude", "a(x) = offset + amplitude·sin(frequency·x + "
       "phase).", "V", -V_MAX, V_MAX, (-5.0, 5.0)),
    _f("load.state_periodic.frequency_per_rad", 1.0, "a(x) frequency", "Cycles of a(x) per radian of shaft "
       "angle.", "1/rad", 0.0, 1.0e3, (0.0, 10.0)),
    _f("load.state_periodic.phase_rad", 0.0, "a(x) phase", "Phase of a(x).", "rad", -1.0e3, 1.0e3,
       (-3.14, 3.14)),
    _f("load.pendulum.gain_v", 0.0, "Pendulum", "Gravity of an emulated pendulum: gain·sin(θ + offset), at 90°.",
       "V", -V_MAX, V_MAX, (0.0, 5.0)),
    _f("load.pendulum.offset_rad", 0.0, "Pendulum offset", "Angle of the pendulum at θ = 0, from hanging.",
       "rad", -1.0e3, 1.0e3, (-3.14, 3.14)),
)


def _check_limits(v: Mapping[str, Value]) -> None:
    build(PIDParams, v, "controller.pid")  # u_min_v < u_max_v: the PID's own rule, checked where the values are


def _check_signals(v: Mapping[str, Value]) -> None:
    check_signal("reference", v)
    check_signal("load.profile", v)


LOOP_UNIT = LoopUnit(rules=(("controller.kind", (("spalc", "rad"), ("smc", "rad"), ("open_loop", "V"))),
                            ("controller.loop", (("velocity", "rad/s"), ("position", "rad")))), otherwise="rad/s")

SETTINGS = SettingSet(RIG + CONTROLLER + REFERENCE + LOAD, LOOP_UNIT, (_check_limits, _check_signals))
declare(FractionalRigParams, SETTINGS, "rig")
declare(ControllerSpec, SETTINGS, "controller")
declare(LoadSpec, SETTINGS, "load")


def _num(v: Mapping[str, Value], path: str) -> float:
    value = v[path]
    assert isinstance(value, int | float)
    return float(value)


def rig_params(v: Mapping[str, Value]) -> FractionalRigParams:
    """The rig the ``rig.*`` settings describe (``v`` validated)."""
    rig = build(FractionalRigParams, v, "rig")
    with under("rig"):
        rig.pack()  # what depends on the period, and on brake and motor together, is checked here
    return rig


def controller_spec(v: Mapping[str, Value]) -> ControllerSpec:
    return build(ControllerSpec, v, "controller")


def load_spec(v: Mapping[str, Value]) -> LoadSpec:
    kind = str(v["load.friction.kind"])
    # Eq. 11's b and c are rates (s/rad); Stribeck's b is a level and c a viscous gain.
    b = _num(v, "load.friction.decay_s_per_rad" if kind == "paper" else "load.friction.static_v")
    c = _num(v, "load.friction.growth_s_per_rad" if kind == "paper" else "load.friction.viscous_v_s_per_rad")
    with under("load"):
        friction = Friction(kind, _num(v, "load.friction.a"), b, c,
                            _num(v, "load.friction.stribeck_velocity_rad_s"))
    with under("load.profile"):
        profile = signal("load.profile", v)
    return build(LoadSpec, v, "load", profile=profile, friction=friction)


def session_config(v: Mapping[str, Value]) -> SessionConfig:
    """The sim config of one session from its (validated) settings."""
    rig = rig_params(v)
    spec = controller_spec(v)
    with under("controller"):
        spec.pack(rig.sample_period_s)  # RC memory must span two samples of this period
    with under("reference"):
        reference = signal("reference", v)
    return SessionConfig(rig=rig, controller=spec, reference=reference, load=load_spec(v))
