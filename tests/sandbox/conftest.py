"""Driving a student's controller in the sandbox on a small plant kept in the test (the parent's side).

The plant is a first-order speed loop, ``τ ω' = K u − ω`` stepped by Euler
at 1 kHz: enough to see that a controller's volts act on something, and
small enough that every hostile test runs in about a second.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

import sandbox
from sandbox import launcher
from tests.conftest import require_sandbox

#: Deadlines loose enough for a shared, loaded CI machine; the hostile tests do not measure speed.
LIMITS = sandbox.Limits(cpu_s=10, start_s=20.0, step_s=2.0)
#: Module code of a student who has read the runner's source: its globals (fds, the protocol's word indices),
#: found on the heap, as ``runner``.
RUNNER = "import gc\nrunner = next(o for o in gc.get_objects() if isinstance(o, dict) and 'SHARED_FD' in o)\n"
PID = """
class Controller:
    def reset(self, params):
        self.dt = params["sample_period_s"]
        self.integral = 0.0

    def step(self, t, m):
        e = m.reference - m.velocity_rad_s
        self.integral += e * self.dt
        return 2.0 * e + 10.0 * self.integral
"""




@dataclass
class Run:
    fault: sandbox.ControllerFault | None
    output: str
    velocity: np.ndarray
    volts: np.ndarray
    uid: int
    seconds: float


def run(code: str, steps: int = 200, k: int = 1, limits: sandbox.Limits = LIMITS, secret: float = 0.0,
        params: dict | None = None, config: sandbox.SandboxConfig | None = None) -> Run:
    """``steps`` periods of ``k`` scenarios; a fault ends the run and is returned, not raised.

    ``secret`` is a number the parent holds (think: the hidden disturbance) and never sends.
    """
    require_sandbox()
    dt, gain, tau = 1e-3, 1.5, 1.0
    omega = np.zeros(k)
    hidden = np.full(k, secret)  # the parent's own: a test that finds it in the child has found a leak
    volts, speeds = [], []
    c = sandbox.SandboxedController(code, [{"sample_period_s": dt, **(params or {})}] * k, (-10.0, 10.0), limits,
                                    config=config)
    t0 = time.monotonic()
    fault = None
    try:
        c.start()
        meas = np.zeros((k, len(sandbox.FIELDS)))
        for n in range(steps):
            meas[:, 0] = n * dt
            meas[:, 1] = 5.0
            meas[:, 4] = omega
            u = c.step(meas)
            omega = omega + dt / tau * (gain * u - omega) + 0.0 * hidden
            volts.append(u)
            speeds.append(omega)
    except sandbox.ControllerFault as exc:
        fault = exc
    finally:
        c.close()
    uid = c.uid
    return Run(fault, c.output if fault is None else fault.output or c.output, np.array(speeds), np.array(volts),
               uid, time.monotonic() - t0)


def assert_slot_empty(uid: int) -> None:
    """Nothing left running as the slot's uid once the run is over (a killed process takes a moment to go)."""
    deadline = time.monotonic() + 3.0
    while launcher.processes_of(uid) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert launcher.processes_of(uid) == []
