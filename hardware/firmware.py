"""The rig board's firmware, emulated: the simulated rig behind the protocol, with the board's converters.

:class:`Firmware` is the board's logic and nothing else: messages in, messages
out, time given by the caller (:mod:`hardware.emulator` serves it on a
pseudo-terminal or TCP). The physics is :class:`sim.rigs.fractional.stepwise.FractionalStepper`
with the physical brake; the board digitises what its instruments read: the
encoder as ×4 quadrature counts of its 1024 lines, the tachometer and the
load-cell conditioner as 12-bit ADC codes, and it drives the motor and brake
amplifiers from 12-bit DAC codes.

Timing: on every tick the period that just ended is stepped with the command
that answered its sample (or, if that command is late, with the last one:
ST_LATE), then the new sample is read and sent. A command that arrives before
the next tick counts as applied from the tick it answers (the latency inside a
period is not modelled); a command that misses its tick is still applied
from the next one (the newest command wins). ``free_running``: a period ends
when its command arrives, or after FREE_RUNNING_GRACE_S of wall time without
it, instead of on a clock (tests run faster than real time; a lost command
still costs a held period).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from sim.controllers.law import ControllerSpec
from sim.daq import DaqParams
from sim.rigs.fractional.batch import SessionConfig
from sim.rigs.fractional.params import FractionalRigParams
from sim.rigs.fractional.stepwise import SENSE_COLUMNS, FractionalStepper

from . import protocol as P

FIRMWARE_VERSION = 3
ADC_BITS = 12
DAC_BITS = 12
#: Volts at the brake coil per volt at the brake DAC (AMC 50A8 in voltage mode): ±10 V → the coil's 24 V.
BRAKE_AMP_GAIN = 2.4
MIN_PERIOD_US = 100
MAX_PERIOD_US = 100_000
MAX_WATCHDOG_MS = 5000
#: The longest idle stretch the plant is caught up over when streaming starts again (s).
MAX_COAST_S = 5.0
#: Free-running: how long a period waits for its command before it ends without it (a lost frame costs this).
FREE_RUNNING_GRACE_S = 0.01
_THETA, _TACH, _FORCE = (SENSE_COLUMNS.index(c) for c in ("theta_m", "tach_v", "force_m"))


def code_of(value_v: float, range_v: float, bits: int) -> int:
    """The bipolar converter code of a voltage (round, clip), as sim.daq.quantise."""
    half = 2 ** (bits - 1)
    return int(min(max(round(value_v / (range_v / half)), -half), half - 1))


def volts_of(code: int, range_v: float, bits: int) -> float:
    return code * range_v / 2 ** (bits - 1)


class Firmware:
    """One board: idle → (CONFIGURE) configured → (START) running → tripped / idle."""

    def __init__(self, seed: int = 0, free_running: bool = False, rig: FractionalRigParams | None = None,
                 board_id: str = "dynolab-emu"):
        self.rig = replace(rig or FractionalRigParams(), brake=replace((rig or FractionalRigParams()).brake,
                                                                       mode="physical"))
        self.rng = np.random.default_rng(seed)
        self.free_running = free_running
        self.board_id = board_id
        self.version = P.PROTOCOL_VERSION
        self.config: P.Configure | None = None
        self.stepper: FractionalStepper | None = None
        self.state = "idle"
        self.latched = 0
        self.sample = 0
        self.started_at_s = 0.0
        self.last_command_s = 0.0
        self.last_step_s = 0.0
        self.pending: P.Command | None = None
        self.held = (0, 0)
        self.bad_frame = False
        self.late_count = 0

    def warm_up(self) -> None:
        """Run the physics once on a throwaway rig: the first period after START must not wait for a compile."""
        spare = FractionalStepper([SessionConfig(rig=self.rig)], np.random.default_rng(0))
        spare.sense()
        spare.actuate(np.zeros(1), coil_v=np.zeros(1))

    # ---- messages ------------------------------------------------------------------------

    def capabilities(self) -> P.Capabilities:
        enc = self.rig.encoder
        return P.Capabilities(self.version, FIRMWARE_VERSION, enc.lines, enc.quadrature, ADC_BITS, DAC_BITS,
                              P.CAP_FREE_RUNNING if self.free_running else 0, MIN_PERIOD_US, MAX_PERIOD_US,
                              MAX_WATCHDOG_MS, self.board_id.encode()[:16])

    def handle(self, msg: P.Message, now_s: float) -> list[P.Message]:
        """The replies to one message from the host."""
        if isinstance(msg, P.Hello):
            return [self.capabilities()]
        if isinstance(msg, P.Heartbeat):
            return [P.HeartbeatAck(msg.seq, self._time_us(now_s), self._status())]
        if isinstance(msg, P.Configure):
            return [self._configure(msg, now_s)]
        if isinstance(msg, P.Command):
            if self.state == "running":
                self.last_command_s = now_s
                if msg.sample == self.sample:
                    self.pending = msg
                elif msg.sample < self.sample:  # late: its period is over, but it is the newest command there is
                    self.held = self._limited(msg.motor_code, msg.brake_code)[:2]
            return []
        if isinstance(msg, P.Start):
            if self.config is None or self.state == "tripped":
                return [P.Error(P.ERR_NOT_CONFIGURED, msg.TYPE)]
            self._coast(now_s)
            self.state, self.sample, self.pending, self.held = "running", 0, None, (0, 0)
            self.started_at_s = self.last_command_s = self.last_step_s = now_s
            return [self._read(now_s, 0)]
        if isinstance(msg, P.Stop):
            self._coast(now_s)
            if self.state == "running":
                self.state = "idle"
            self.held = (0, 0)
            return []
        if isinstance(msg, P.EStop):
            return self._trip(P.ST_ESTOP, now_s)
        if isinstance(msg, P.Clear):
            self._coast(now_s)
            self.latched = 0
            if self.state == "tripped":
                self.state = "idle"
            return []
        return [P.Error(P.ERR_UNKNOWN_TYPE, msg.TYPE)]

    def _configure(self, msg: P.Configure, now_s: float) -> P.Configured:
        if not MIN_PERIOD_US <= msg.period_us <= MAX_PERIOD_US:
            return P.Configured(P.CFG_BAD_PERIOD, msg.period_us, msg.watchdog_ms)
        if not 0 < msg.watchdog_ms <= MAX_WATCHDOG_MS:
            return P.Configured(P.CFG_BAD_WATCHDOG, msg.period_us, msg.watchdog_ms)
        ranges = (msg.motor_dac_range_v, msg.brake_dac_range_v, msg.tach_adc_range_v, msg.loadcell_adc_range_v)
        if not all(0.0 < r <= 10.0 for r in ranges):
            return P.Configured(P.CFG_BAD_RANGE, msg.period_us, msg.watchdog_ms)
        self._coast(now_s)
        rig = replace(self.rig, sample_period_s=msg.period_us * 1e-6,
                      daq=DaqParams(bits=ADC_BITS, dac_range_v=msg.motor_dac_range_v, tach_range_v=msg.tach_adc_range_v,
                                    loadcell_range_v=msg.loadcell_adc_range_v))
        session = SessionConfig(rig=rig, controller=ControllerSpec(kind="open_loop"))
        if self.stepper is None:
            self.stepper = FractionalStepper([session], self.rng)
        else:  # the shaft keeps turning through a reconfiguration
            self.stepper.configure(0, session)
        self.config = msg
        if self.state == "running":
            self.state = "idle"
        self.last_step_s = now_s
        return P.Configured(P.CFG_OK, msg.period_us, msg.watchdog_ms)

    # ---- time ----------------------------------------------------------------------------

    def period_s(self) -> float:
        return self.config.period_us * 1e-6 if self.config else math.inf

    def due(self, now_s: float) -> bool:
        """Whether the running board's next tick is due (free-running: its command has arrived)."""
        if self.state != "running":
            return False
        if self.free_running:
            # Its command, or FREE_RUNNING_GRACE_S of wall time without it (then held, ST_LATE).
            return self.pending is not None or now_s >= self.last_step_s + FREE_RUNNING_GRACE_S
        return now_s >= self.started_at_s + (self.sample + 1) * self.period_s()

    def next_tick_s(self) -> float:
        return self.started_at_s + (self.sample + 1) * self.period_s()

    def watchdog(self, now_s: float) -> list[P.Message]:
        """Trip if running and no command arrived within the watchdog time."""
        if self.state == "running" and self.config and now_s - self.last_command_s > self.config.watchdog_ms * 1e-3:
            return self._trip(P.ST_WATCHDOG, now_s)
        return []

    def tick(self, now_s: float) -> list[P.Message]:
        """End the period of the current sample, read and send the next one."""
        assert self.stepper is not None and self.config is not None
        cfg = self.config
        status = 0
        if self.pending is not None:
            motor_code, brake_code = self.pending.motor_code, self.pending.brake_code
            self.pending = None
        else:
            motor_code, brake_code = self.held
            status |= P.ST_LATE
            self.late_count += 1
        motor_code, brake_code, clamped = self._limited(motor_code, brake_code)
        status |= clamped
        self.held = (motor_code, brake_code)
        self._step(motor_code, brake_code)
        self.last_step_s = now_s
        self.sample += 1
        frame = self._read(now_s, status)
        speed = abs(volts_of(frame.tach_code, cfg.tach_adc_range_v, ADC_BITS) / cfg.tach_gain_v_per_rad_s)
        if speed > cfg.speed_max_rad_s:
            return self._trip(P.ST_OVERSPEED, now_s)
        return [frame]

    def _limited(self, motor_code: int, brake_code: int) -> tuple[int, int, int]:
        """The board's own limits on its outputs: the declared motor voltage, a brake that only brakes."""
        assert self.config is not None
        status = 0
        limit_code = code_of(self.config.motor_voltage_max_v, self.config.motor_dac_range_v, DAC_BITS)
        if abs(motor_code) > limit_code:
            motor_code = int(math.copysign(limit_code, motor_code))
            status |= P.ST_MOTOR_CLAMPED
        if brake_code < 0:
            brake_code = 0
            status |= P.ST_BRAKE_CLAMPED
        return motor_code, brake_code, status

    # ---- the rig -------------------------------------------------------------------------

    def _step(self, motor_code: int, brake_code: int) -> None:
        assert self.stepper is not None and self.config is not None
        u = volts_of(motor_code, self.config.motor_dac_range_v, DAC_BITS)
        coil = BRAKE_AMP_GAIN * volts_of(max(brake_code, 0), self.config.brake_dac_range_v, DAC_BITS)
        self.stepper.actuate(np.array([u]), coil_v=np.array([coil]))

    def _coast(self, now_s: float) -> None:
        """Step the idle or tripped plant (outputs off) up to now."""
        if self.stepper is None or self.state == "running":
            return
        n = int(min(now_s - self.last_step_s, MAX_COAST_S) / self.period_s())
        for _ in range(max(n, 0)):
            self._step(0, 0)
        self.last_step_s = now_s

    def _read(self, now_s: float, status: int) -> P.Sensor:
        assert self.stepper is not None and self.config is not None
        cfg, rig = self.config, self.stepper.configs[0].rig
        sensed = self.stepper.sense()[0]
        encoder = int(round(sensed[_THETA] / rig.encoder.resolution_rad))
        tach = code_of(sensed[_TACH] * rig.tach.gain_v_per_rad_s, cfg.tach_adc_range_v, ADC_BITS)
        force = code_of(sensed[_FORCE] * rig.loadcell.conditioner_v_per_n, cfg.loadcell_adc_range_v, ADC_BITS)
        if self.bad_frame:
            status |= P.ST_BAD_FRAME
            self.bad_frame = False
        return P.Sensor(self.sample & 0xFFFFFFFF, self._time_us(now_s), encoder, tach, force, self.held[0],
                        self.held[1], status | self._status())

    def _trip(self, bit: int, now_s: float) -> list[P.Message]:
        """Motor 0 V, brake released, latched; one last sensor frame tells the host why."""
        was_running = self.state == "running"
        self.latched |= bit
        self.held = (0, 0)
        self.pending = None
        if self.stepper is None:
            return []
        self._coast(now_s)
        self.state = "tripped"
        if was_running:
            return [self._read(now_s, 0)]
        return []

    def _status(self) -> int:
        s = self.latched
        if self.state == "running":
            s |= P.ST_RUNNING
        if self.free_running:
            s |= P.ST_FREE_RUNNING
        return s

    def _time_us(self, now_s: float) -> int:
        if self.free_running and self.config is not None:
            return (self.sample * self.config.period_us) & 0xFFFFFFFF
        return int(now_s * 1e6) & 0xFFFFFFFF

    def outputs(self) -> dict[str, float | str | int]:
        """What the board drives now (for the emulator's inspection channel)."""
        cfg = self.config
        motor = volts_of(self.held[0], cfg.motor_dac_range_v, DAC_BITS) if cfg else 0.0
        brake = BRAKE_AMP_GAIN * volts_of(self.held[1], cfg.brake_dac_range_v, DAC_BITS) if cfg else 0.0
        return {"state": self.state, "latched": self.latched, "motor_v": motor, "brake_coil_v": brake,
                "sample": self.sample, "late": self.late_count}


__all__ = ["BRAKE_AMP_GAIN", "Firmware", "code_of", "volts_of"]
