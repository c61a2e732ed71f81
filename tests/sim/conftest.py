"""Shared set-ups for the fractional rig's tests.

Most oracles are about the physics, so most tests want a rig whose sensors
tell the truth: velocity straight from the state, converters off, no noise.
The tests that are about the sensors switch them back on one at a time.
"""

from __future__ import annotations

from dataclasses import replace

import control as ct
import pytest

from sim import ControllerSpec, FractionalRigParams, LoadSpec, PIDParams, SessionConfig, Waveform
from sim.daq import DaqParams
from sim.loadcell import LoadCellParams
from sim.motor import MotorParams
from sim.tachometer import TachParams


def _quiet_rig(**changes) -> FractionalRigParams:
    quiet = FractionalRigParams(velocity_source="ideal", daq=DaqParams(enabled=False),
                                tach=TachParams(noise_rad_per_s=0.0), loadcell=LoadCellParams(noise_n=0.0))
    return replace(quiet, **changes)


def _open_loop(volts: float | Waveform, rig: FractionalRigParams | None = None, load: float | Waveform = 0.0,
               **session) -> SessionConfig:
    """The amplifier driven straight from a waveform (V); the brake asked for ``load`` (V equivalent)."""
    command = volts if isinstance(volts, Waveform) else Waveform.constant(float(volts))
    profile = load if isinstance(load, Waveform) else Waveform.constant(float(load))
    return SessionConfig(rig=rig if rig is not None else _quiet_rig(), controller=ControllerSpec(kind="open_loop"),
                         reference=command, load=LoadSpec(profile=profile), **session)


@pytest.fixture
def quiet_rig():
    """Factory: a rig with ideal sensors; keyword arguments replace its fields."""
    return _quiet_rig


@pytest.fixture
def open_loop():
    """Factory: a session whose amplifier command is a waveform, no controller."""
    return _open_loop


def _discrete_pid_loop(dt: float, pid: PIDParams, motor: MotorParams | None = None) -> ct.StateSpace:
    """The sim's velocity loop as python-control sees it: the ZOH motor and the
    PID's own difference equations (forward-Euler integral, backward-Euler
    filtered derivative on the measurement). Input r; outputs y and u."""
    a, b = (motor or MotorParams()).state_space()
    plant = ct.c2d(ct.ss(a[:3, :3], b[:3, :1], [[0, 0, 1]], [[0]]), dt, "zoh", inputs="u", outputs="y")
    z = ct.tf([1, 0], [1], dt)
    kp, ki, kd, n = pid.kp, pid.ki, pid.kd, pid.derivative_filter_rad_s
    pi = ct.ss(kp + ki * dt / (z - 1), inputs="e", outputs="u_pi")
    deriv = ct.ss(-kd * n * (z - 1) / ((1 + n * dt) * z - 1), inputs="y", outputs="u_d")
    error = ct.summing_junction(["r", "-y"], "e", dt=dt)
    command = ct.summing_junction(["u_pi", "u_d"], "u", dt=dt)
    return ct.interconnect([plant, pi, deriv, error, command], inputs="r", outputs=["y", "u"])


@pytest.fixture
def discrete_pid_loop():
    """Factory: (dt, PIDParams) → the discrete closed velocity loop, r → (y, u)."""
    return _discrete_pid_loop
