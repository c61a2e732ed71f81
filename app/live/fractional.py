"""The fractional-horsepower rig behind the live-session API: its setup schema
(SI units, sim's defaults) and its translation to :class:`sim.SessionConfig`."""

from __future__ import annotations

from dataclasses import replace
from typing import Literal

from pydantic import Field

from sim import fractional as F
from sim.brake import BrakeParams
from sim.controllers import ACFCParams, AFCParams, ControllerSpec, PIDParams, RCParams, SMCParams, SPALCParams
from sim.controllers.layout import KINDS
from sim.daq import DaqParams
from sim.encoder import EncoderParams
from sim.loadcell import LoadCellParams
from sim.loads import Friction, LoadSpec, Pendulum, StatePeriodic
from sim.rig_params import MAX_VELOCITY_WINDOW, FractionalRigParams
from sim.tachometer import TachParams

from ..errors import InvalidInput
from .engines import Engine
from .waveform import BIG, Bounded, SetupModel, WaveformSetup

_PID, _AFC, _RC, _ACFC, _SP, _SMC = PIDParams(), AFCParams(), RCParams(), ACFCParams(), SPALCParams(), SMCParams()
_SPEC, _RIG, _TACH, _LC, _DAQ = ControllerSpec(), FractionalRigParams(), TachParams(), LoadCellParams(), DaqParams()
#: Repetitive control remembers one period; this caps the memory every session of a batch carries.
MAX_RC_MEMORY_SAMPLES = 1 << 16


class AFCSetup(SetupModel):
    omega_rad_s: float = Field(_AFC.omega_rad_s, gt=0, le=BIG, description="Disturbance frequency cancelled (rad/s).")
    gain: float = Field(_AFC.gain, ge=0, le=BIG, description="Adaptation gain (1/s per loop unit²).")


class RCSetup(SetupModel):
    period_s: float = Field(_RC.period_s, gt=0, le=3600, description="Period the repetitive controller learns (s).")
    cutoff_rad_s: float = Field(_RC.cutoff_rad_s, gt=0, le=BIG, description="Robustness low-pass q(s) (rad/s).")
    gain: float = Field(_RC.gain, gt=0, le=BIG, description="Learning gain (dimensionless).")


class ACFCSetup(SetupModel):
    k: float = Field(_ACFC.k, gt=0, le=BIG, description="Observer gain.")
    mu: float = Field(_ACFC.mu, ge=1, le=10, description="Observer exponent (≥ 1).")


class SPALCSetup(SetupModel):
    alpha: float = Field(_SP.alpha, gt=0, le=BIG, description="Error-dynamics pole α (1/s).")
    lam: float = Field(_SP.lam, gt=0, le=BIG, description="Error-dynamics pole λ (1/s).")
    gain: float = Field(_SP.gain, ge=0, le=BIG, description="Learning gain K.")
    trajectory_period_rad: float = Field(_SP.trajectory_period_rad, gt=0, le=BIG,
                                         description="Distance over which the disturbance repeats (rad).")


class SMCSetup(SetupModel):
    law: Literal["switching", "reduced", "boundary_layer"] = _SMC.law
    a1: float = Field(_SMC.a1, gt=0, le=BIG, description="Surface slope a₁ (1/s).")
    k: float = Field(_SMC.k, ge=0, le=BIG, description="Switching gain, law 1 (V).")
    kv: Bounded = Field(_SMC.kv, description="Velocity feedback (V·s/rad).")
    kc: Bounded = Field(_SMC.kc, description="Gravity compensation (V).")
    ks: float = Field(_SMC.ks, ge=0, le=BIG, description="Switching gain, laws 2 and 3 (V).")
    boundary_layer: float = Field(_SMC.boundary_layer, gt=0, le=BIG, description="Boundary layer φ (rad/s).")


class ControllerSetup(SetupModel):
    """The control law and its gains. Loop unit: rad/s (velocity loop) or rad (position loop)."""

    kind: Literal[KINDS] = _SPEC.kind  # type: ignore[valid-type]
    loop: Literal["velocity", "position"] = _SPEC.loop
    kp: Bounded = Field(_PID.kp, description="Proportional gain (V per loop unit).")
    ki: Bounded = Field(_PID.ki, description="Integral gain (V per loop unit·s).")
    kd: Bounded = Field(_PID.kd, description="Derivative gain (V·s per loop unit).")
    derivative_filter_rad_s: float = Field(_PID.derivative_filter_rad_s, gt=0, le=BIG,
                                           description="Derivative low-pass corner N (rad/s).")
    derivative_on: Literal["measurement", "error"] = _PID.derivative_on
    u_min_v: Bounded = Field(_PID.u_min_v, description="Lower output limit (V).")
    u_max_v: Bounded = Field(_PID.u_max_v, description="Upper output limit (V).")
    plant_gain: float = Field(_SPEC.plant_gain, gt=0, le=BIG, description="Nominal motor gain K ((rad/s)/V).")
    plant_time_constant_s: float = Field(_SPEC.plant_time_constant_s, gt=0, le=BIG,
                                         description="Nominal motor time constant τ (s).")
    afc: AFCSetup = AFCSetup()
    rc: RCSetup = RCSetup()
    acfc: ACFCSetup = ACFCSetup()
    spalc: SPALCSetup = SPALCSetup()
    smc: SMCSetup = SMCSetup()


class FrictionSetup(SetupModel):
    kind: Literal["none", "paper", "coulomb_viscous", "stribeck"] = "none"
    a: Bounded = Field(0.0, description="Coulomb level (V).")
    b: Bounded = Field(0.0, description="paper: decay (s/rad); stribeck: static level (V).")
    c: Bounded = Field(0.0, description="Viscous term (V·s/rad).")
    stribeck_velocity_rad_s: float = Field(0.1, gt=0, le=BIG)


class StatePeriodicSetup(SetupModel):
    """``a(x) sgn v`` with ``a(x) = offset_v + amplitude_v·sin(frequency_per_rad·x + phase_rad)``."""

    offset_v: Bounded = 0.0
    amplitude_v: Bounded = 0.0
    frequency_per_rad: Bounded = 1.0
    phase_rad: Bounded = 0.0


class PendulumSetup(SetupModel):
    """Emulated pendulum gravity ``gain_v·sin(θ + offset_rad)``."""

    gain_v: Bounded = 0.0
    offset_rad: Bounded = 0.0


class LoadSetup(WaveformSetup):
    """What the brake applies: a time profile (the waveform fields, in motor-volt
    equivalents, V) plus friction and state-dependent terms."""

    brake_mode: Literal["physical", "emulated"] = BrakeParams().mode
    friction: FrictionSetup = FrictionSetup()
    state_periodic: StatePeriodicSetup = StatePeriodicSetup()
    pendulum: PendulumSetup = PendulumSetup()


class SensorSetup(SetupModel):
    quantisation: bool = Field(True, description="Quantise the DAQ converters and the encoder.")
    daq_bits: int = Field(_DAQ.bits, ge=4, le=24)
    encoder_lines: int = Field(EncoderParams().lines, ge=1, le=1 << 20)
    tach_noise_rad_s: float = Field(_TACH.noise_rad_per_s, ge=0, le=BIG, description="Tachometer noise σ (rad/s).")
    tach_time_constant_s: float = Field(_TACH.time_constant_s, gt=0, le=10)
    loadcell_noise_n: float = Field(_LC.noise_n, ge=0, le=BIG, description="Load-cell noise σ (N).")
    velocity_source: Literal["tach", "encoder", "ideal"] = _RIG.velocity_source
    velocity_window: int = Field(_RIG.velocity_window, ge=1, le=MAX_VELOCITY_WINDOW,
                                 description="Encoder velocity: samples differenced.")
    computation_delay: bool = Field(_RIG.computation_delay, description="Apply the output one sample late.")


class FractionalSetup(SetupModel):
    sample_period_s: float = Field(_RIG.sample_period_s, gt=0, le=0.1, description="Control period (s).")
    controller: ControllerSetup = ControllerSetup()
    reference: WaveformSetup = WaveformSetup(kind="step", amplitude=10.0, start_s=0.5)
    load: LoadSetup = LoadSetup()
    sensors: SensorSetup = SensorSetup()


def _controller(c: ControllerSetup) -> ControllerSpec:
    return ControllerSpec(
        kind=c.kind, loop=c.loop,
        pid=PIDParams(kp=c.kp, ki=c.ki, kd=c.kd, derivative_filter_rad_s=c.derivative_filter_rad_s,
                      u_min_v=c.u_min_v, u_max_v=c.u_max_v, derivative_on=c.derivative_on),
        afc=AFCParams(omega_rad_s=c.afc.omega_rad_s, gain=c.afc.gain),
        rc=RCParams(period_s=c.rc.period_s, cutoff_rad_s=c.rc.cutoff_rad_s, gain=c.rc.gain),
        acfc=ACFCParams(k=c.acfc.k, mu=c.acfc.mu),
        spalc=SPALCParams(alpha=c.spalc.alpha, lam=c.spalc.lam, gain=c.spalc.gain,
                          trajectory_period_rad=c.spalc.trajectory_period_rad),
        smc=SMCParams(law=c.smc.law, a1=c.smc.a1, k=c.smc.k, kv=c.smc.kv, kc=c.smc.kc, ks=c.smc.ks,
                      boundary_layer=c.smc.boundary_layer),
        plant_gain=c.plant_gain, plant_time_constant_s=c.plant_time_constant_s)


def _load(s: LoadSetup) -> LoadSpec:
    f, sp, p = s.friction, s.state_periodic, s.pendulum
    return LoadSpec(profile=s.to_waveform(),
                    friction=Friction(f.kind, f.a, f.b, f.c, f.stribeck_velocity_rad_s),
                    state_periodic=StatePeriodic(sp.offset_v, sp.amplitude_v, sp.frequency_per_rad, sp.phase_rad),
                    pendulum=Pendulum(p.gain_v, p.offset_rad))


def _rig(s: FractionalSetup) -> FractionalRigParams:
    n = s.sensors
    return replace(
        _RIG, sample_period_s=s.sample_period_s, computation_delay=n.computation_delay,
        velocity_source=n.velocity_source, velocity_window=n.velocity_window,
        brake=replace(_RIG.brake, mode=s.load.brake_mode),
        daq=replace(_RIG.daq, bits=n.daq_bits, enabled=n.quantisation),
        encoder=replace(_RIG.encoder, lines=n.encoder_lines, enabled=n.quantisation),
        tach=replace(_RIG.tach, noise_rad_per_s=n.tach_noise_rad_s, time_constant_s=n.tach_time_constant_s),
        loadcell=replace(_RIG.loadcell, noise_n=n.loadcell_noise_n))


_SECTION_OF = (("pid.", "controller"), ("afc", "controller"), ("rc.", "controller"), ("acfc", "controller"),
               ("spalc", "controller"), ("smc", "controller"), ("controller", "controller"),
               ("friction", "load"), ("brake", "load"), ("waveform", "reference"), ("square", "reference"),
               ("chirp", "reference"), ("table", "reference"), ("sample_period", "sample_period_s"))


class FractionalEngine(Engine):
    rig = "fractional"
    columns = F.COLUMNS
    setup_model = FractionalSetup
    row_arrays = ("rig", "ctrl", "waves", "loads", "state", "ctrl_state", "history", "memory", "rng_state")
    #: The memory row grows to the longest any member needs; new rows are padded.
    padded_arrays = ("memory",)

    def build(self, setup: FractionalSetup) -> F.SessionConfig:
        dt = setup.sample_period_s
        c = setup.controller
        if c.kind == "rc" and c.rc.period_s / dt > MAX_RC_MEMORY_SAMPLES:
            raise InvalidInput(f"rc.period_s / sample_period_s may be at most {MAX_RC_MEMORY_SAMPLES} samples "
                               f"on a live rig, got {c.rc.period_s / dt:.0f}", field="controller.rc.period_s")
        if not c.u_min_v < c.u_max_v:
            raise InvalidInput("u_min_v must be below u_max_v", field="controller.u_min_v")
        try:
            config = F.SessionConfig(rig=_rig(setup), controller=_controller(c),
                                     reference=setup.reference.to_waveform(), load=_load(setup.load))
            # Packing is where sim checks what depends on the period (e.g. RC memory).
            config.rig.pack()
            config.controller.pack(dt)
            config.controller.memory_len(dt)
        except ValueError as exc:
            raise InvalidInput(str(exc), field=_field_of(str(exc))) from exc
        return config

    def sample_period_s(self, setup: FractionalSetup) -> float:
        return setup.sample_period_s

    def new_batch(self, configs, rng):
        return F.FractionalBatch(configs, rng)

    def units(self, setup: FractionalSetup) -> dict[str, str]:
        kind = setup.controller.kind
        loop = {"velocity": "rad/s", "position": "rad"}[setup.controller.loop]
        if kind in ("smc", "spalc"):  # both track the angle whatever the loop setting
            loop = "rad"
        elif kind == "open_loop":
            loop = "V"
        units = dict(F.UNITS)
        for name in ("reference", "error"):
            units[name] = loop
        return units


def _field_of(message: str) -> str | None:
    for prefix, section in _SECTION_OF:
        if message.startswith(prefix):
            return section
    return None
