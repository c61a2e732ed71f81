"""The DC motor and its voltage amplifier (AMC 50A8), as one linear system.

States ``[v_amp, i_a, ω, θ]``; inputs ``[u_cmd (V), T_load (N·m)]``. The
armature (R, L, Kt) and the inertia J and viscous friction b are chosen so
that the whole reduces to the paper's identified velocity plant
``K/(τs+1)`` = 1.52/(1.01s+1): the DC gain is exactly K and the slow pole
exactly −1/τ, the armature and amplifier poles sit far above it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import ClassVar

import numpy as np
from scipy.linalg import expm

from .errors import SettingError
from .settings.declared import Declared


@dataclass(frozen=True)
class MotorParams(Declared):
    gain_rad_s_per_v: float = 1.52
    time_constant_s: float = 1.01
    resistance_ohm: float = 2.0
    inductance_h: float = 2.0e-3
    torque_const_nm_per_a: float = 0.05
    amplifier_lag_s: float = 1.0 / (2.0 * math.pi * 2500.0)
    amplifier_limit_v: float = 12.0
    # Limits a session's settings bound; an oracle runs the model without them.
    open_above: ClassVar[tuple[str, ...]] = ("amplifier_limit_v",)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.viscous_nm_s_per_rad < 0 or self.inertia_kg_m2 <= 0:
            raise SettingError(self.path_of("gain_rad_s_per_v"), "motor gain and time constant cannot be met by "
                               "this armature: lower the torque constant or raise the gain")

    @property
    def total_damping_nm_s_per_rad(self) -> float:
        """R·b + k² = k/K fixes the DC gain; returned as b (N·m·s/rad)."""
        k, r = self.torque_const_nm_per_a, self.resistance_ohm
        return (k / self.gain_rad_s_per_v - k * k) / r

    @property
    def viscous_nm_s_per_rad(self) -> float:
        return self.total_damping_nm_s_per_rad

    @property
    def inertia_kg_m2(self) -> float:
        """J that puts a root of (Ls+R)(Js+b)+k² exactly at s = −1/τ."""
        k, r, ind = self.torque_const_nm_per_a, self.resistance_ohm, self.inductance_h
        b, tau = self.total_damping_nm_s_per_rad, self.time_constant_s
        return (ind * b / tau - (r * b + k * k)) / (ind / tau**2 - r / tau)

    @property
    def volt_to_nm(self) -> float:
        """Torque equal at steady state to one volt at the armature: k/R."""
        return self.torque_const_nm_per_a / self.resistance_ohm

    def state_space(self, extra_damping_nm_s_per_rad: float = 0.0,
                    extra_inertia_kg_m2: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Continuous (A, B). b and J are the identified totals, the brake's drag
        and rotor included (the paper identified the plant with the brake on
        the shaft); ``extra_*`` is what a different brake adds beyond that one."""
        k, r, ind = self.torque_const_nm_per_a, self.resistance_ohm, self.inductance_h
        j = self.inertia_kg_m2 + extra_inertia_kg_m2
        b = self.viscous_nm_s_per_rad + extra_damping_nm_s_per_rad
        if j <= 0 or b < 0:
            raise SettingError("brake.rotor_inertia_kg_m2",
                               "brake drag/rotor inertia below the identified ones leave no motor inertia or damping")
        ta = self.amplifier_lag_s
        a = np.array([
            [-1 / ta, 0, 0, 0],
            [1 / ind, -r / ind, -k / ind, 0],
            [0, k / j, -b / j, 0],
            [0, 0, 1, 0],
        ])
        bm = np.array([[1 / ta, 0], [0, 0], [0, -1 / j], [0, 0]])
        return a, bm

    def poles(self) -> np.ndarray:
        return np.sort(np.linalg.eigvals(self.state_space()[0]).real)


def discretise(a: np.ndarray, b: np.ndarray, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of (A, B) via one matrix exponential.

    Remembered by value (read-only arrays): every configure packs a rig's three blocks, and a live change of
    anything — a hung weight, a gain — configures again with the same plant; scipy's expm was most of what
    a configure cost (60 % of the sampling lab's audit).
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return _discretise(a.tobytes(), a.shape, b.tobytes(), b.shape, float(dt_s))


@lru_cache(maxsize=4096)
def _discretise(a_bytes: bytes, a_shape: tuple[int, ...], b_bytes: bytes, b_shape: tuple[int, ...],
                dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    a = np.frombuffer(a_bytes).reshape(a_shape)
    b = np.frombuffer(b_bytes).reshape(b_shape)
    n, m = b.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = a
    block[:n, n:] = b
    e = expm(block * dt_s)
    ad, bd = e[:n, :n].copy(), e[:n, n:].copy()
    ad.setflags(write=False)
    bd.setflags(write=False)
    return ad, bd


def discretise_stuck(motor: MotorParams, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """The amplifier–armature pair while the shaft is held (ω = 0)."""
    a, b = motor.state_space()
    return discretise(a[:2, :2], b[:2, :1], dt_s)
