"""The batched engine for fractional-horsepower rigs.

:class:`FractionalBatch` holds many independent sessions (each with its
own parameters, controller, reference, load and noise seed) in arrays of
shape ``(n_sessions, …)`` and advances them all with one compiled call.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ...batch import RowArrays
from ...controllers import row as CL
from ...controllers.law import ControllerSpec
from ...noise import seed_states
from ...trace import Trace
from ...waveforms import WAVE_LEN, Waveform
from . import kernel as K
from .loads import LOAD_LEN, LoadSpec
from .params import MAX_VELOCITY_WINDOW, RIG_LEN, FractionalRigParams

#: One row per control period. The sampled columns (``t``, ``reference``,
#: ``position``, ``velocity``, ``loadcell_force``, ``error``) are what the
#: instruments read at the period's start, ``control`` what the DAC holds over
#: it; ``theta``, ``omega`` and ``coil_current`` are the true states at its
#: end (time t + dt), so a plot of true against measured is offset by one dt.
COLUMNS = K.COLUMNS
UNITS = {"t": "s", "reference": "loop unit", "position": "rad", "velocity": "rad/s", "control": "V",
         "disturbance": "V (motor-volt equivalent)", "error": "loop unit", "theta": "rad", "omega": "rad/s",
         "brake_torque": "N·m", "loadcell_force": "N", "coil_current": "A", "calibration_torque": "N·m",
         "afc.theta1": "V", "afc.theta2": "V",
         "rc.correction": "loop unit", "acfc.a_hat": "V", "acfc.z": "V", "spalc.a_hat": "rad/s²",
         "spalc.distance": "rad", "smc.surface": "rad/s"}


@dataclass(frozen=True)
class SessionConfig:
    """One student's rig: physics, controller, reference and load."""

    rig: FractionalRigParams = field(default_factory=FractionalRigParams)
    controller: ControllerSpec = field(default_factory=ControllerSpec)
    reference: Waveform = field(default_factory=lambda: Waveform.constant(0.0))
    load: LoadSpec = field(default_factory=LoadSpec)
    initial_angle_rad: float = 0.0
    initial_velocity_rad_s: float = 0.0


class FractionalBatch(RowArrays):
    """Many fractional rigs stepped together. ``rng`` seeds every session's noise.

    Implements :mod:`sim.batch`'s interface.
    """

    row_arrays = ("rig", "ctrl", "waves", "loads", "state", "ctrl_state", "history", "memory", "rng_state")
    #: The memory row grows to the longest any member needs; joined rows are padded.
    padded_arrays = ("memory",)

    def __init__(self, configs: Sequence[SessionConfig], rng: np.random.Generator):
        n = len(configs)
        if n == 0:
            raise ValueError("a batch needs at least one session")
        self.configs: list[SessionConfig] = list(configs)
        self.rig = np.zeros((n, RIG_LEN))
        self.ctrl = CL.PARAMETERS.zeros(n)
        self.waves = np.zeros((n, 2, WAVE_LEN))
        self.loads = np.zeros((n, LOAD_LEN))
        self.state = np.zeros((n, K.N_STATES))
        self.ctrl_state = CL.STATE.zeros(n)
        self.history = np.zeros((n, MAX_VELOCITY_WINDOW))
        self.memory = np.zeros((n, 1))
        self.rng_state = seed_states(rng, n)
        for i, config in enumerate(self.configs):
            self.configure(i, config)
            self.reset(i)

    @property
    def n_sessions(self) -> int:
        return self.state.shape[0]

    def configure(self, i: int, config: SessionConfig) -> None:
        """Change session ``i``'s setup; its state (and recording time) carries on."""
        dt = config.rig.sample_period_s
        self.rig[i] = config.rig.pack()
        self.ctrl[i] = config.controller.pack(dt)
        self.waves[i, 0] = config.reference.pack()
        self.waves[i, 1] = config.load.profile.pack()
        self.loads[i] = config.load.pack()
        needed = config.controller.memory_len(dt)
        if needed > self.memory.shape[1]:
            grown = np.zeros((self.n_sessions, needed))
            grown[:, : self.memory.shape[1]] = self.memory
            self.memory = grown
        old = self.configs[i]
        if old.controller.kind != config.controller.kind:
            self.ctrl_state[i] = 0.0
            self.memory[i] = 0.0
        self.configs[i] = config

    def reset(self, i: int) -> None:
        """Put session ``i`` back at rest at t = 0 with fresh controller state."""
        config = self.configs[i]
        self.state[i] = 0.0
        self.state[i, K.X_THETA] = config.initial_angle_rad
        self.state[i, K.X_OMEGA] = config.initial_velocity_rad_s
        self.state[i, K.X_TACH] = config.initial_velocity_rad_s
        self.ctrl_state[i] = 0.0
        self.history[i] = 0.0
        self.memory[i] = 0.0

    def faulted(self) -> np.ndarray:
        """Sessions frozen because their state stopped being finite."""
        return self.state[:, K.X_FAULT] != 0.0

    def advance(self, n_steps: int, out: np.ndarray | None = None) -> np.ndarray:
        """Step every session ``n_steps`` periods; rows are ``COLUMNS``."""
        if n_steps < 0:
            raise ValueError("n_steps must be non-negative")
        if out is None:
            out = np.empty((self.n_sessions, n_steps, K.N_COLUMNS))
        K.run(self.rig, self.ctrl, self.waves, self.loads, self.state, self.ctrl_state, self.history,
              self.memory, self.rng_state, n_steps, out)
        return out

    def run(self, duration_s: float) -> list[Trace]:
        """Run every session for ``duration_s`` from where it is; one Trace each."""
        dt = float(self.rig[0, 0])
        if not np.allclose(self.rig[:, 0], dt):
            raise ValueError("run() needs one sample period for the whole batch; use advance()")
        n_steps = int(round(duration_s / dt))
        out = self.advance(n_steps)
        return [Trace.from_array(COLUMNS, out[i], UNITS) for i in range(self.n_sessions)]


def simulate(config: SessionConfig, duration_s: float, seed: int = 0) -> Trace:
    """Run one session from rest: the common case of a single experiment."""
    return FractionalBatch([config], np.random.default_rng(seed)).run(duration_s)[0]
