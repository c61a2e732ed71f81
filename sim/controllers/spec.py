"""One description of a session's controller, packed for the kernel."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..motor import MotorParams
from ..settings.declared import Declared
from . import layout as L
from .acfc import ACFCParams
from .afc import AFCParams
from .pid import PIDParams
from .repetitive import RCParams
from .smc import LAWS, SMCParams
from .spalc import SPALCParams

_MOTOR = MotorParams()


@dataclass(frozen=True)
class ControllerSpec(Declared):
    """``kind`` picks the law; the base PID/PD is used by pid, afc, rc, acfc.

    ``plant_gain`` and ``plant_time_constant_s`` are the controller's nominal
    model of the motor (ACFC and SPALC need one), not the rig's true values;
    by default the identified plant the default motor is built to.
    """

    kind: str = "pid"
    loop: str = "velocity"
    pid: PIDParams = PIDParams()
    afc: AFCParams = AFCParams()
    rc: RCParams = RCParams()
    acfc: ACFCParams = ACFCParams()
    spalc: SPALCParams = SPALCParams()
    smc: SMCParams = SMCParams()
    plant_gain: float = _MOTOR.gain_rad_s_per_v
    plant_time_constant_s: float = _MOTOR.time_constant_s

    def memory_len(self, dt_s: float) -> int:
        if self.kind == "rc":
            return self.rc.memory_samples(dt_s)
        if self.kind == "spalc":
            return 2 * L.SPALC_RING
        return 0

    def pack(self, dt_s: float) -> np.ndarray:
        row = np.zeros(L.CTRL_LEN)
        row[L.C_KIND] = L.KINDS.index(self.kind)
        row[L.C_LOOP] = L.LOOPS.index(self.loop)
        p = self.pid
        row[L.C_KP], row[L.C_KI], row[L.C_KD] = p.kp, p.ki, p.kd
        row[L.C_DFILT], row[L.C_UMIN], row[L.C_UMAX] = p.derivative_filter_rad_s, p.u_min_v, p.u_max_v
        row[L.C_DERIV_ON_ERROR] = float(p.derivative_on == "error")
        row[L.C_AFC_OMEGA], row[L.C_AFC_GAIN] = self.afc.omega_rad_s, self.afc.gain
        if self.kind == "rc":
            row[L.C_RC_LEN] = self.rc.memory_samples(dt_s)
        row[L.C_RC_POLE] = math.exp(-self.rc.cutoff_rad_s * dt_s)
        row[L.C_RC_GAIN] = self.rc.gain
        row[L.C_ACFC_K], row[L.C_ACFC_MU] = self.acfc.k, self.acfc.mu
        row[L.C_PLANT_M] = self.plant_time_constant_s / self.plant_gain
        row[L.C_PLANT_K] = self.plant_gain
        sp = self.spalc
        row[L.C_SP_ALPHA], row[L.C_SP_LAMBDA] = sp.alpha, sp.lam
        row[L.C_SP_GAIN], row[L.C_SP_PERIOD] = sp.gain, sp.trajectory_period_rad
        m = self.smc
        row[L.C_SMC_LAW] = LAWS.index(m.law)
        row[L.C_SMC_A1], row[L.C_SMC_K] = m.a1, m.k
        row[L.C_SMC_KV], row[L.C_SMC_KC], row[L.C_SMC_KS] = m.kv, m.kc, m.ks
        row[L.C_SMC_PHI] = m.boundary_layer
        return row
