"""The batched engine of the dynamic dynamometer (paper 000).

:class:`DynamicBatch` holds many independent dynamometer sessions — each
with its own rig, drive torque, emulated load and LV gains — in arrays of
shape ``(n_sessions, …)`` and advances them all with one compiled call.
:func:`simulate_ideal` runs the same drive machine on the real desired load,
the comparison the paper's error figures draw.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ...batch import RowArrays
from ...errors import SettingError
from ...noise import seed_states
from ...trace import Trace
from ...waveforms import WAVE_LEN, Waveform
from . import kernel as K
from .loads import LOAD_LEN, Q_WD, Q_WL, LoadModel, pack_load
from .lv import LV_LEN, LVParams
from .params import RIG_LEN, DynamicRigParams

COLUMNS = K.COLUMNS
IDEAL_COLUMNS = K.IDEAL_COLUMNS
UNITS = {"t": "s", "drive_torque": "N·m", "load_torque": "N·m", "drive_current": "A", "load_current": "A",
         "drive_voltage": "V", "load_voltage": "V", "velocity": "rad/s", "position": "rad",
         "measured_velocity": "rad/s", "transducer_torque": "N·m", "shaft_torque": "N·m", "gap": "rad",
         "trajectory_velocity": "rad/s", "load_side_velocity": "rad/s", "load_command": "N·m",
         "drive_command": "N·m"}
#: The ideal run's sub-step: the armature pole is at R/L = 100 s⁻¹ and the
#: backlash shaft rings near 26 rad/s, so 10 µs leaves RK4's error far
#: below the emulation's.
IDEAL_SUBSTEP_S = 1.0e-5


@dataclass(frozen=True)
class DynamicSessionConfig:
    """One dynamometer: the rig, the drive's torque demand, the load to emulate.

    ``load=None`` leaves the load machine idle (no emulation).
    """

    rig: DynamicRigParams = field(default_factory=DynamicRigParams)
    drive_torque: Waveform = field(default_factory=lambda: Waveform.square(-10.0, 10.0, 2.0))
    load: LoadModel = None
    lv: LVParams = field(default_factory=LVParams)
    initial_velocity_rad_s: float = 0.0

    def __post_init__(self) -> None:
        if not math.isfinite(self.initial_velocity_rad_s):
            raise SettingError("initial_velocity_rad_s", "must be finite")


def _steps(duration_s: float, dt: float) -> int:
    if not (math.isfinite(duration_s) and duration_s >= 0):
        raise SettingError("duration_s", f"must be non-negative, got {duration_s!r}")
    return int(round(duration_s / dt))


def _common_period(rig: np.ndarray) -> float:
    dt = float(rig[0, 0])
    if not np.allclose(rig[:, 0], dt):
        raise SettingError("rig.sample_period_s", "run() needs one period for the whole batch; use advance()")
    return dt


class DynamicBatch(RowArrays):
    """Many dynamometers stepped together. ``rng`` seeds every session's noise.

    Implements :mod:`sim.batch`'s interface.
    """

    row_arrays = ("rig", "loads", "lv", "waves", "state", "rng_state")

    def __init__(self, configs: Sequence[DynamicSessionConfig], rng: np.random.Generator):
        n = len(configs)
        if n == 0:
            raise ValueError("a batch needs at least one session")
        self.configs: list[DynamicSessionConfig] = list(configs)
        self.rig = np.zeros((n, RIG_LEN))
        self.loads = np.zeros((n, LOAD_LEN))
        self.lv = np.zeros((n, LV_LEN))
        self.waves = np.zeros((n, WAVE_LEN))
        self.state = np.zeros((n, K.N_STATES))
        self.rng_state = seed_states(rng, n)
        for i, config in enumerate(self.configs):
            self.configure(i, config)
            self.reset(i)

    @property
    def n_sessions(self) -> int:
        return self.state.shape[0]

    def configure(self, i: int, config: DynamicSessionConfig) -> None:
        """Change session ``i``'s setup; its state carries on."""
        self.rig[i] = config.rig.pack()
        self.loads[i] = pack_load(config.load, config.rig)
        self.lv[i] = config.lv.pack(config.rig)
        self.waves[i] = config.drive_torque.pack()
        self.configs[i] = config

    def reset(self, i: int) -> None:
        """Put session ``i`` back at t = 0, at its initial speed, currents zero."""
        self.state[i] = 0.0
        self.state[i, K.X_W] = self.configs[i].initial_velocity_rad_s

    def faulted(self) -> np.ndarray:
        return self.state[:, K.X_FAULT] != 0.0

    def advance(self, n_steps: int, out: np.ndarray | None = None) -> np.ndarray:
        """Step every session ``n_steps`` periods; rows are ``COLUMNS``."""
        if n_steps < 0:
            raise ValueError("n_steps must be non-negative")
        if out is None:
            out = np.empty((self.n_sessions, n_steps, K.N_COLUMNS))
        K.run(self.rig, self.loads, self.lv, self.waves, self.state, self.rng_state, n_steps, out)
        return out

    def run(self, duration_s: float) -> list[Trace]:
        """Run every session for ``duration_s`` from where it is; one Trace each."""
        out = self.advance(_steps(duration_s, _common_period(self.rig)))
        return [Trace.from_array(COLUMNS, out[i], UNITS) for i in range(self.n_sessions)]


def simulate(config: DynamicSessionConfig, duration_s: float, seed: int = 0) -> Trace:
    """Run one dynamometer from rest."""
    return DynamicBatch([config], np.random.default_rng(seed)).run(duration_s)[0]


def simulate_ideal(configs: Sequence[DynamicSessionConfig], duration_s: float) -> list[Trace]:
    """The drive machine of each config on its real desired load, sampled
    like the dynamometer; the LV gains and the load machine play no part."""
    n = len(configs)
    if n == 0:
        raise ValueError("simulate_ideal needs at least one config")
    rig = np.stack([c.rig.pack() for c in configs])
    loads = np.stack([pack_load(c.load, c.rig) for c in configs])
    waves = np.stack([c.drive_torque.pack() for c in configs])
    dt = _common_period(rig)
    n_sub = max(1, math.ceil(dt / IDEAL_SUBSTEP_S - 1e-9))
    y = np.zeros((n, K.N_IDEAL_STATES))
    for i, c in enumerate(configs):
        y[i, K.Y_Q + Q_WD] = c.initial_velocity_rad_s
        y[i, K.Y_Q + Q_WL] = c.initial_velocity_rad_s
    n_steps = _steps(duration_s, dt)
    out = np.empty((n, n_steps, K.N_IDEAL_COLUMNS))
    K.run_ideal(rig, loads, waves, y, n_sub, n_steps, out)
    return [Trace.from_array(IDEAL_COLUMNS, out[i], UNITS) for i in range(n)]
