"""The real-time process: closes the loop at the board's control period, on the server host.

One process per connected rig (started by :func:`hardware.connect`), never the
web server's event loop. The board is the clock: each SENSOR frame is decoded
into SI readings, the session's built-in law runs on them (the same
:mod:`sim.controllers.law` code the simulator runs), its load is turned into a
brake-coil voltage, both outputs pass the safety limits, and the COMMAND goes
back for that sample. Each period's row (sim.rigs.fractional.batch.COLUMNS) goes into
shared memory (:mod:`hardware.shared_rows`) for ``BoardRig.advance``; faults,
clamps and the board's capabilities go back over a pipe.

Timing, per run (since connect or the last reset), counted in 1 µs histograms:
``jitter`` is |interval between consecutive sensor frames' arrival − period|
(board tick, link and host scheduling together; 0 in free-running mode, where
there is no clock), ``latency`` the time from a frame's arrival to its command
written, ``missed_deadlines`` the periods in which the board had no fresh
command at its tick (its ST_LATE bit) plus frames lost on the way.
"""

from __future__ import annotations

import math
import os
import time
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

from sim.controllers.law import LawRunner
from sim.rigs.fractional.batch import COLUMNS, SessionConfig
from sim.rigs.fractional.brake import coil_voltage_for
from sim.rigs.fractional.loads import friction, state_load
from sim.rigs.fractional.params import MAX_VELOCITY_WINDOW
from sim.waveforms import evaluate

from . import protocol as P
from .firmware import BRAKE_AMP_GAIN, code_of, volts_of
from .limits import LimitGuard, SafetyLimits
from .link import BoardSilent, BoardTripped, Link, LinkCorrupt, LinkError
from .shared_rows import STATES, SharedRows

_C = {name: i for i, name in enumerate(COLUMNS)}
#: The columns a board cannot measure: NaN in its rows.
UNMEASURED = ("disturbance", "theta", "omega", "brake_torque", "coil_current")


class _Session:
    """The packed pieces of a SessionConfig the loop needs each period."""

    def __init__(self, config: SessionConfig, law: LawRunner | None = None):
        rig = config.rig
        self.config = config
        self.dt = rig.sample_period_s
        if law is None:
            law = LawRunner(config.controller, config.reference, self.dt)
        else:
            law.configure(config.controller, config.reference, self.dt)
        self.law = law
        self.position_loop = config.controller.loop == "position"
        self.load_wave = config.load.profile.pack()
        self.load_row = config.load.pack()
        self.state_terms = bool(self.load_row[5] or self.load_row[6] or self.load_row[9])
        self.encoder_rad = rig.encoder.resolution_rad
        self.tach_gain = rig.tach.gain_v_per_rad_s
        self.lc_gain = rig.loadcell.conditioner_v_per_n
        self.velocity = rig.velocity_source
        self.window = rig.velocity_window
        self.delay = rig.computation_delay
        self.daq = rig.daq
        self.volt_to_nm = rig.motor.volt_to_nm
        self.brake = rig.brake
        # The dead weights the student says hang on the real arm: recorded as declared, not measured.
        self.calibration_nm = rig.calibration.torque_nm


class RealtimeLoop:
    def __init__(self, conn: Connection, rows: SharedRows, address: str, config: SessionConfig,
                 limits: SafetyLimits, options: dict[str, Any]):
        self.conn, self.rows, self.address = conn, rows, address
        self.limits = limits
        self.options = options
        self.session = _Session(config)
        self.guard = LimitGuard(limits, config.rig.motor, config.rig.brake, self.session.dt)
        self.link: Link | None = None
        self.caps: P.Capabilities | None = None
        self.t_offset = 0.0
        self.theta_offset = 0.0
        self.last_t = -math.inf
        self.last_theta = 0.0
        self.origin: tuple[int, int] | None = None  # (sample, encoder count) of t = 0
        self.history = np.zeros(MAX_VELOCITY_WINDOW)
        self.u_prev = 0.0
        self.reconnects = 0
        self.closing = False
        self._template = np.zeros(len(COLUMNS))
        self._template[[_C[name] for name in UNMEASURED]] = np.nan
        self._new_run()

    # ---- lifecycle -----------------------------------------------------------------------

    def main(self) -> None:
        while not self.closing:
            try:
                self._connect()
                self._stream()
            except LinkError as exc:
                self._fault(str(exc))
                self._wait_after_fault()
        self._set_state("closed")

    def _connect(self) -> None:
        self._set_state("connecting")
        self.link = Link(self.address)
        self.caps = self.link.handshake(self.options.get("handshake_timeout_s", 1.0))
        _, rtt = self.link.heartbeat(1)
        self.rows.set("link_rtt_s", rtt)
        free_running = bool(self.caps.flags & P.CAP_FREE_RUNNING)
        self.rows.set("free_running", float(free_running))
        scheduler = _real_time_priority(None if free_running else self.options.get("rt_priority", DEFAULT_RT_PRIORITY))
        self.link.send(P.Clear())
        self._configure_board()
        self.conn.send(("ready", {"board": self.caps.name, "protocol": self.caps.version,
                                  "firmware": self.caps.firmware, "encoder_lines": self.caps.encoder_lines,
                                  "adc_bits": self.caps.adc_bits, "dac_bits": self.caps.dac_bits,
                                  "free_running": free_running, "scheduler": scheduler}))

    def _configure_board(self) -> None:
        assert self.link is not None
        s, lim = self.session, self.limits
        self.watchdog_ms = int(self.options.get("watchdog_ms", 50))
        self.link.configure(P.Configure(
            int(round(s.dt * 1e6)), self.watchdog_ms, s.daq.dac_range_v, s.daq.dac_range_v, s.daq.tach_range_v,
            s.daq.loadcell_range_v, lim.motor_voltage_max_v, lim.motor_current_max_a, lim.speed_max_rad_s,
            lim.brake_power_max_w, lim.brake_temperature_max_c, s.tach_gain))
        self.rows.set("period_s", s.dt)
        self.expected = 0
        self.origin = None
        self.link.send(P.Start())
        self._set_state("running")

    def _stream(self) -> None:
        assert self.link is not None
        link = self.link
        timeout = float(self.options.get("link_timeout_s", 0.1))
        max_bad = int(self.options.get("max_bad_frames_per_s", 20))
        last_good = time.monotonic()
        window_start, window_bad = last_good, 0
        polled = last_good
        while True:
            msgs = link.receive(min(timeout, 0.02))
            now = time.monotonic()
            for msg in msgs:
                if isinstance(msg, P.Sensor):
                    self._period(msg, now)
                    last_good = now
            # Requests from the BoardRig are rare: look every 2 ms, not every period (a select each), and
            # between periods, so that a reconfigured board's count never meets a frame of the old run.
            if now - polled > 0.002:
                polled = now
                if self.conn.poll() and self._command():
                    return
            bad = link.reader.crc_errors + link.reader.bad_frames
            if now - window_start >= 1.0:
                window_start, window_bad = now, bad
            if bad - window_bad > max_bad:
                raise LinkCorrupt(self._corrupt_message(bad - window_bad, now - window_start))
            if now - last_good > timeout:
                if bad - window_bad:
                    raise LinkCorrupt(self._corrupt_message(bad - window_bad, now - window_start))
                raise BoardSilent(f"the rig board stopped answering: no sensor frame for {timeout * 1e3:.0f} ms after "
                                  f"sample {self.expected - 1} (board hung or powered off?)")

    def _corrupt_message(self, bad: int, span_s: float) -> str:
        r = self.link.reader if self.link else P.FrameReader()
        return (f"the link to the rig board is corrupt: {bad} bad frames in {max(span_s, 1e-3):.2f} s "
                f"({r.crc_errors} CRC errors, {r.bad_frames} undecodable, {r.garbage_bytes} bytes of garbage since "
                "connecting): check the cable, its screen and the baud rate")

    def _fault(self, message: str) -> None:
        """Make the rig safe (motor 0 V, brake released), keep the rows, tell the BoardRig."""
        self._publish()
        if self.link is not None:
            try:
                self.link.send(P.Stop())
            except LinkError:
                pass
            self.link.close()
            self.link = None
        self._set_state("faulted")
        self.conn.send(("fault", message))

    def _wait_after_fault(self) -> None:
        while not self.closing:
            if self.conn.poll(0.5):
                name = self._recv()
                if name == "reconnect":
                    self.reconnects += 1
                    self.rows.set("reconnects", self.reconnects)
                    self.t_offset, self.theta_offset = self.last_t + self.session.dt, self.last_theta
                    return

    def _recv(self) -> str:
        try:
            name, *args = self.conn.recv()
        except (EOFError, OSError):  # the BoardRig's process is gone: stop the rig
            self.closing = True
            return "close"
        if name == "close":
            self.closing = True
        elif name == "configure":
            self.session = _Session(args[0], self.session.law)
            self.guard = LimitGuard(self.limits, args[0].rig.motor, args[0].rig.brake, self.session.dt)
        elif name == "reset":
            self._reset()
            self.conn.send(("reset", self.rows.written()))  # the rows before this one belong to the old run
        elif name == "estop":
            if self.link is not None:
                self.link.send(P.EStop())
        return str(name)

    def _command(self) -> bool:
        """Handle one request from the BoardRig while streaming; True to stop streaming."""
        old_dt = self.session.dt
        name = self._recv()
        if name == "close":
            if self.link is not None:
                try:
                    self.link.send(P.Stop())
                except LinkError:
                    pass
                self.link.close()
                self.link = None
            return True
        if name == "estop":
            raise BoardTripped("e-stop: the rig was stopped by an instructor or the session (motor 0 V, brake "
                               "released)")
        if name == "configure" and self.session.dt != old_dt and self.link is not None:
            self.t_offset, self.theta_offset = self.last_t + old_dt, self.last_theta
            self.link.send(P.Stop())
            self._configure_board()
        return False

    def _reset(self) -> None:
        self.session.law.reset()
        self.t_offset = 0.0
        self.theta_offset = 0.0
        self.origin = None
        self.history[:] = 0.0
        self.u_prev = 0.0
        self.last_t = -math.inf
        self._new_run()

    def _new_run(self) -> None:
        self.rows.clear_histograms()
        self.prev_arrival = math.nan
        self.missed = 0
        self.lost = 0
        self.reordered = 0
        self.run_samples = 0
        self.clamps = 0

    def _set_state(self, state: str) -> None:
        self.rows.set("state", STATES.index(state))

    # ---- one period ----------------------------------------------------------------------

    def _period(self, frame: P.Sensor, arrival: float) -> None:
        s, link = self.session, self.link
        assert link is not None and self.caps is not None
        if frame.status & P.ST_TRIPPED:  # a trip's frame repeats the sample it tripped in: look first
            raise BoardTripped(_trip_message(frame.status, self.watchdog_ms, self.limits))
        if frame.sample < self.expected:
            self.reordered += 1
            return
        if frame.sample > self.expected:
            self.lost += frame.sample - self.expected
            self.missed += frame.sample - self.expected
        self.expected = frame.sample + 1
        if frame.status & P.ST_LATE:
            self.missed += 1
        if self.origin is None:
            self.origin = (frame.sample, frame.encoder_count)
        k = frame.sample - self.origin[0]
        t = self.t_offset + k * s.dt
        bits = self.caps.adc_bits
        theta_m = self.theta_offset + (frame.encoder_count - self.origin[1]) * s.encoder_rad
        tach_v = volts_of(frame.tach_code, s.daq.tach_range_v, bits) / s.tach_gain
        force_m = volts_of(frame.loadcell_code, s.daq.loadcell_range_v, bits) / s.lc_gain
        v_m = self._velocity(k, theta_m, tach_v)

        law = s.law
        u = law(t, theta_m, v_m)
        if s.delay:
            u, self.u_prev = self.u_prev, u
        d = float(evaluate(s.load_wave, t) + friction(s.load_row, v_m))
        if s.state_terms:
            d += float(state_load(s.load_row, theta_m, v_m))
        coil = float(coil_voltage_for(d * s.volt_to_nm, s.brake.torque_per_amp, s.brake.coil_resistance_ohm,
                                      s.brake.coil_limit_v))
        out = self.guard.clamp(u if math.isfinite(u) else 0.0, coil, v_m)
        dac_bits = self.caps.dac_bits
        motor_code = code_of(out.motor_v, s.daq.dac_range_v, dac_bits)
        brake_code = code_of(out.brake_coil_v / BRAKE_AMP_GAIN, s.daq.dac_range_v, dac_bits)
        link.send(P.Command(frame.sample, motor_code, brake_code))
        sent = time.monotonic()
        u_out = volts_of(motor_code, s.daq.dac_range_v, dac_bits)
        law.observe(v_m, u_out)

        row = self._template.copy()
        r = law.reference_at(t)
        row[_C["t"]], row[_C["reference"]], row[_C["position"]], row[_C["velocity"]] = t, r, theta_m, v_m
        row[_C["control"]] = u_out
        row[_C["error"]] = r - (theta_m if s.position_loop else v_m)
        row[_C["loadcell_force"]] = force_m
        row[_C["calibration_torque"]] = s.calibration_nm
        law.fill_internal(row)
        self.rows.append(row)
        self.last_t, self.last_theta = t, theta_m

        if out.flags:
            self.clamps += 1
            if self.clamps == 1 or self.clamps % 1000 == 0:
                self.conn.send(("clamp", out.message, dict(self.guard.counts)))
        if not math.isfinite(u):
            self.conn.send(("clamp", f"the controller gave {u!r} V: sent 0 V", dict(self.guard.counts)))
        if not (self.caps.flags & P.CAP_FREE_RUNNING) and not math.isnan(self.prev_arrival):
            self.rows.count(self.rows.jitter, abs(arrival - self.prev_arrival - s.dt))
        self.prev_arrival = arrival
        self.rows.count(self.rows.latency, sent - arrival)
        self.run_samples += 1
        if self.run_samples % 100 == 1:
            self._publish()

    def _velocity(self, k: int, theta_m: float, tach_v: float) -> float:
        """The configured velocity estimate, as sim.rigs.fractional.kernel's (a board has no "ideal": the tach)."""
        s = self.session
        self.history[k % MAX_VELOCITY_WINDOW] = theta_m
        if s.velocity != "encoder":
            return tach_v
        window = min(s.window, k)
        if window == 0:
            return 0.0
        return (theta_m - self.history[(k - window) % MAX_VELOCITY_WINDOW]) / (window * s.dt)

    def _publish(self) -> None:
        rows = self.rows
        rows.set("samples", rows.written())
        rows.set("run_samples", self.run_samples)
        rows.set("lost_frames", self.lost)
        rows.set("reordered_frames", self.reordered)
        rows.set("missed_deadlines", self.missed)
        rows.set("clamps", self.clamps)
        rows.set("brake_temperature_c", self.guard.temperature_c)
        if self.link is not None:
            r = self.link.reader
            rows.set("crc_errors", r.crc_errors)
            rows.set("bad_frames", r.bad_frames)
            rows.set("garbage_bytes", r.garbage_bytes)


#: SCHED_FIFO priority of the loop on a board with its own clock (the loop sleeps in select 90 % of a period).
DEFAULT_RT_PRIORITY = 10


def _real_time_priority(priority: int | None) -> str:
    """Ask for SCHED_FIFO at ``priority`` (None or 0: leave the scheduling alone); the policy in force.

    Not for a free-running emulator: there the loop never sleeps long and would starve the host."""
    if priority:
        try:  # needs CAP_SYS_NICE or an RLIMIT_RTPRIO; without it the loop runs at normal priority
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
        except (PermissionError, OSError):
            pass
    return "SCHED_FIFO" if os.sched_getscheduler(0) == os.SCHED_FIFO else "SCHED_OTHER"


def warm_up() -> None:
    """Compile (or load from numba's cache) everything a period calls, so the first period is not late."""
    session = _Session(SessionConfig())
    u = session.law(0.0, 0.0, 0.0)
    session.law.observe(0.0, u)
    evaluate(session.load_wave, 0.0)
    friction(session.load_row, 0.0)
    state_load(session.load_row, 0.0, 0.0)
    coil_voltage_for(0.0, 1.0, 1.0, 1.0)


def _trip_message(status: int, watchdog_ms: int, limits: SafetyLimits) -> str:
    if status & P.ST_ESTOP:
        return "e-stop: the rig board latched its e-stop (motor 0 V, brake released)"
    if status & P.ST_OVERSPEED:
        return (f"the rig board stopped the rig: the shaft ran faster than the {limits.speed_max_rad_s:g} rad/s "
                "speed limit (motor 0 V, brake released)")
    return (f"the rig board's watchdog stopped the rig: it had no command for {watchdog_ms} ms (the server's loop "
            "stalled or the link lost commands); motor 0 V, brake released")


def run(conn: Connection, shm_name: str, capacity: int, address: str, config: SessionConfig,
        limits: SafetyLimits, options: dict[str, Any]) -> None:
    """The process's entry point (multiprocessing target)."""
    warm_up()  # a no-op after the forkserver's preload (hardware.preload)
    rows = SharedRows(capacity, len(COLUMNS), name=shm_name)
    loop = RealtimeLoop(conn, rows, address, config, limits, options)
    try:
        loop.main()
    finally:
        if loop.link is not None:
            try:
                loop.link.send(P.Stop())
            except LinkError:
                pass
            loop.link.close()
        rows.close()
