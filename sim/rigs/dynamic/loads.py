"""Loads the dynamic dynamometer emulates, as the systems they describe.

Each load is a desired mechanical system on the drive's shaft: the drive's
own rotor (its inertia and friction, from the rig) plus the load. The LV
controller integrates it as its trajectory system T, and the ``ideal``
comparison integrates it coupled to a real drive machine. States of a
desired system are ``[θ_d, ω_d, θ_L, ω_L, stuck]``; rigid loads keep the
load side equal to the drive side.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..._jit import kernel
from ...errors import SettingError
from ...settings.declared import Declared
from .params import DynamicRigParams

LOAD_KINDS = ("none", "inertia", "backlash", "stiction")
K_NONE, K_INERTIA, K_BACKLASH, K_STICTION = range(len(LOAD_KINDS))

P_KIND = 0
P_JD = 1  # drive side (the drive machine's rotor)
P_FD = 2
P_JL = 3  # load side; on a rigid load it adds to the drive side
P_FL = 4
P_K = 5
P_ALPHA = 6
P_STATIC = 7
P_COULOMB = 8
P_BAND = 9
LOAD_LEN = 10

Q_THD = 0
Q_WD = 1
Q_THL = 2
Q_WL = 3
Q_STUCK = 4
Q_LEN = 5


@dataclass(frozen=True)
class InertiaLoad(Declared):
    """A first-order load rigidly on the drive's shaft (paper 000, eq. 5):
    J_T ω' = T_e − f_T ω with J_T, f_T the drive's plus these."""

    inertia_kg_m2: float = 0.08
    friction_nm_s_per_rad: float = 0.01

    def pack(self, rig: DynamicRigParams) -> np.ndarray:
        return _row(K_INERTIA, rig, self.inertia_kg_m2, self.friction_nm_s_per_rad)


@dataclass(frozen=True)
class BacklashShaftLoad(Declared):
    """A load on a compliant shaft through a 1:1 gearbox with backlash (eqs. 6–7):
    J_d θ_d'' + f_d θ_d' + K x = T_e, J_L θ_L'' + f_L θ_L' = K x,
    x = deadzone(θ_d − θ_L, α): no torque while the gap is open."""

    stiffness_nm_per_rad: float = 50.0
    backlash_rad: float = 0.02
    inertia_kg_m2: float = 0.3
    friction_nm_s_per_rad: float = 0.0015

    def pack(self, rig: DynamicRigParams) -> np.ndarray:
        row = _row(K_BACKLASH, rig, self.inertia_kg_m2, self.friction_nm_s_per_rad)
        row[P_K] = self.stiffness_nm_per_rad
        row[P_ALPHA] = self.backlash_rad
        return row


@dataclass(frozen=True)
class StictionLoad(Declared):
    """A rigid load with static and Coulomb friction: held while
    |T_e| ≤ the breakaway torque, then resisted by the Coulomb torque."""

    inertia_kg_m2: float = 0.08
    friction_nm_s_per_rad: float = 0.01
    breakaway_torque_nm: float = 6.0
    coulomb_torque_nm: float = 4.0
    #: Below this speed a sliding load that loses its drive sticks (Karnopp).
    stick_band_rad_s: float = 1.0e-3

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.coulomb_torque_nm > self.breakaway_torque_nm:
            raise SettingError(self.path_of("coulomb_torque_nm"), "must not exceed the breakaway torque")

    def pack(self, rig: DynamicRigParams) -> np.ndarray:
        row = _row(K_STICTION, rig, self.inertia_kg_m2, self.friction_nm_s_per_rad)
        row[P_STATIC] = self.breakaway_torque_nm
        row[P_COULOMB] = self.coulomb_torque_nm
        row[P_BAND] = self.stick_band_rad_s
        return row


LoadModel = InertiaLoad | BacklashShaftLoad | StictionLoad | None


def _row(kind: int, rig: DynamicRigParams, inertia: float, friction: float) -> np.ndarray:
    row = np.zeros(LOAD_LEN)
    row[P_KIND] = kind
    row[P_JD] = rig.drive.inertia_kg_m2
    row[P_FD] = rig.drive.friction_nm_s_per_rad
    row[P_JL] = inertia
    row[P_FL] = friction
    return row


def pack_load(load: LoadModel, rig: DynamicRigParams) -> np.ndarray:
    """``None`` is no emulation: the load machine idles, and the desired
    system is the bare rig (both rotors), so the ideal run checks the engine."""
    if load is None:
        return _row(K_NONE, rig, rig.load.inertia_kg_m2, rig.load.friction_nm_s_per_rad)
    return load.pack(rig)


@kernel
def deadzone(d, alpha):
    if d > alpha:
        return d - alpha
    if d < -alpha:
        return d + alpha
    return 0.0


@kernel
def direction(row, q, te):
    """Sense the Coulomb friction opposes: the motion's, or the torque's at breakaway."""
    w = q[Q_WD]
    if w > 0.0:
        return 1.0
    if w < 0.0:
        return -1.0
    if te > row[P_STATIC]:
        return 1.0
    if te < -row[P_STATIC]:
        return -1.0
    return 0.0


@kernel
def accelerations(row, thd, wd, thl, wl, te, sense):
    """(θ_d'', θ_L'') of the desired system at a state, drive torque ``te``."""
    kind = int(row[P_KIND])
    if kind == K_BACKLASH:
        shaft = row[P_K] * deadzone(thd - thl, row[P_ALPHA])
        return (te - row[P_FD] * wd - shaft) / row[P_JD], (shaft - row[P_FL] * wl) / row[P_JL]
    j = row[P_JD] + row[P_JL]
    a = (te - (row[P_FD] + row[P_FL]) * wd - row[P_COULOMB] * sense) / j
    return a, a


@kernel
def shaft_torque(row, thd, wd, thl, te, ad):
    """Torque the drive passes into the load, what a transducer there reads.
    The backlash shaft's is K·x itself, so it is exactly zero in the gap."""
    if int(row[P_KIND]) == K_BACKLASH:
        return row[P_K] * deadzone(thd - thl, row[P_ALPHA])
    return te - row[P_FD] * wd - row[P_JD] * ad


@kernel
def settle(row, q, te, sense):
    """Karnopp after a step of a stiction load: a load that stopped, or
    crawls inside the stick band, is held unless the torque breaks it away."""
    w = q[Q_WD]
    stopped = w * sense <= 0.0
    if stopped or abs(w) < row[P_BAND]:
        if abs(te) <= row[P_STATIC]:
            q[Q_WD] = 0.0
            q[Q_STUCK] = 1.0
        elif stopped:
            q[Q_WD] = 0.0
    q[Q_THL] = q[Q_THD]
    q[Q_WL] = q[Q_WD]


@kernel
def _derivs(row, thd, wd, thl, wl, te, sense):
    ad, al = accelerations(row, thd, wd, thl, wl, te, sense)
    return wd, ad, wl, al


@kernel
def trajectory_step(row, q, te0, te1, h):
    """Advance the desired system by ``h`` under a drive torque going
    linearly from ``te0`` to ``te1`` (classical RK4)."""
    kind = int(row[P_KIND])
    sense = 0.0
    if kind == K_STICTION:
        if q[Q_STUCK] != 0.0:
            if abs(te1) <= row[P_STATIC]:
                return
            q[Q_STUCK] = 0.0
        sense = direction(row, q, te1)
        if sense == 0.0:
            q[Q_WD] = 0.0
            q[Q_STUCK] = 1.0
            return
    tm = 0.5 * (te0 + te1)
    y0, y1, y2, y3 = q[Q_THD], q[Q_WD], q[Q_THL], q[Q_WL]
    k10, k11, k12, k13 = _derivs(row, y0, y1, y2, y3, te0, sense)
    g = 0.5 * h
    k20, k21, k22, k23 = _derivs(row, y0 + g * k10, y1 + g * k11, y2 + g * k12, y3 + g * k13, tm, sense)
    k30, k31, k32, k33 = _derivs(row, y0 + g * k20, y1 + g * k21, y2 + g * k22, y3 + g * k23, tm, sense)
    k40, k41, k42, k43 = _derivs(row, y0 + h * k30, y1 + h * k31, y2 + h * k32, y3 + h * k33, te1, sense)
    s = h / 6.0
    q[Q_THD] = y0 + s * (k10 + 2.0 * k20 + 2.0 * k30 + k40)
    q[Q_WD] = y1 + s * (k11 + 2.0 * k21 + 2.0 * k31 + k41)
    q[Q_THL] = y2 + s * (k12 + 2.0 * k22 + 2.0 * k32 + k42)
    q[Q_WL] = y3 + s * (k13 + 2.0 * k23 + 2.0 * k33 + k43)
    if kind == K_STICTION:
        settle(row, q, te1, sense)
    elif kind != K_BACKLASH:
        q[Q_THL] = q[Q_THD]
        q[Q_WL] = q[Q_WD]
