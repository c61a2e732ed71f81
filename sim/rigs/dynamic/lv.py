"""Local Vector (LV) control of the dynamometer's load machine (paper 000, §II).

Each control period, steps (i)–(vi) of the paper:

(iv) the behaviour reference R is reset to the measured state S, so the
     control never depends on how well the last step mapped S onto R;
(i, v) the trajectory system T — the desired load, simulated — has been
     advanced over the period that just ended, with the drive torque
     measured at both of its ends;
(i)  R's derivative at the reset state is the desired system's, plus
     proportional feedback pulling R onto T:
     ``θ_R'' = a_desired(S, T_e) + K_ω (ω_T − ω_S) + K_θ (θ_T − θ_S)``;
(ii, iii) the load torque changes by ``(θ_R'' − θ_S'')/ĝ``. Each step then
     closes the fraction g/ĝ of the acceleration gap (g = 1/J_rig, the
     true input gain): any ĝ > g/2 converges, but only ĝ ≥ g never
     overshoots, which is why the paper insists on it.
(vi) repeat.

The behaviour model of the backlash shaft switches as eq. (8): its shaft
torque is K·deadzone(θ_S − θ_L^T, α), exactly zero while the gap is open.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..._jit import kernel
from ...settings.declared import Declared
from .loads import (
    K_BACKLASH,
    K_STICTION,
    P_ALPHA,
    P_COULOMB,
    P_FD,
    P_FL,
    P_JD,
    P_JL,
    P_K,
    P_KIND,
    Q_STUCK,
    Q_THD,
    Q_THL,
    Q_WD,
    deadzone,
    direction,
)
from .params import DynamicRigParams

V_SPEED_GAIN = 0
V_ANGLE_GAIN = 1
V_G_HAT = 2
LV_LEN = 3


@dataclass(frozen=True)
class LVParams(Declared):
    """Gains of the LV controller.

    ``g_hat_factor`` sets ĝ = factor / J_rig. The update converges for
    factor > 0.5 and, the paper found, is safe only for factor ≥ 1 (ĝ at
    least the true input gain); 1.2 leaves room for a J_rig that is 20 %
    larger than believed.
    """

    speed_gain_per_s: float = 50.0
    angle_gain_per_s2: float = 0.0
    g_hat_factor: float = 1.2

    def pack(self, rig: DynamicRigParams) -> np.ndarray:
        row = np.zeros(LV_LEN)
        row[V_SPEED_GAIN] = self.speed_gain_per_s
        row[V_ANGLE_GAIN] = self.angle_gain_per_s2
        row[V_G_HAT] = self.g_hat_factor / rig.inertia_kg_m2
        return row


@kernel
def behaviour(load, c, q, te, theta_s, omega_s):
    """(θ_R'', shaft torque of the behaviour model) at the measured state."""
    kind = int(load[P_KIND])
    shaft = 0.0
    if kind == K_BACKLASH:
        shaft = load[P_K] * deadzone(theta_s - q[Q_THL], load[P_ALPHA])
        model = (te - load[P_FD] * omega_s - shaft) / load[P_JD]
    elif kind == K_STICTION and (q[Q_STUCK] != 0.0 or direction(load, q, te) == 0.0):
        # T is held: R's own dynamics are rest, the gains alone hold S there.
        model = 0.0
    else:
        friction = load[P_COULOMB] * direction(load, q, te)
        model = (te - (load[P_FD] + load[P_FL]) * omega_s - friction) / (load[P_JD] + load[P_JL])
    return (model + c[V_SPEED_GAIN] * (q[Q_WD] - omega_s) + c[V_ANGLE_GAIN] * (q[Q_THD] - theta_s)), shaft


@kernel
def lv_update(u_prev, accel_r, accel_s, g_hat, u_max):
    """Step (iii); the clip keeps the increment form from winding up."""
    u = u_prev + (accel_r - accel_s) / g_hat
    if u > u_max:
        return u_max
    if u < -u_max:
        return -u_max
    return u
