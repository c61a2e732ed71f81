"""One description of a session's controller, packed for the kernel."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..motor import MotorParams
from ..settings.declared import Declared
from .acfc import ACFCParams
from .afc import AFCParams
from .pid import PIDParams
from .repetitive import RCParams
from .row import COMMON, KINDS, LOOPS, PARAMETERS
from .smc import SMCParams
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

    def law_params(self) -> tuple[Declared, ...]:
        return (self.pid, self.afc, self.rc, self.acfc, self.spalc, self.smc)

    def memory_len(self, dt_s: float) -> int:
        """The memory row's length the law needs (repetitive control's delay line, SPALC's ring)."""
        memory_len = getattr(getattr(self, self.kind, None), "memory_len", None)
        return int(memory_len(dt_s)) if memory_len is not None else 0

    def pack(self, dt_s: float) -> np.ndarray:
        """The parameter row: what every law shares, then each law's own slots, packed by the law."""
        self.memory_len(dt_s)  # the law's own checks of the period (RC's delay must span two samples)
        row = PARAMETERS.zeros()
        row[COMMON.kind] = KINDS.index(self.kind)
        row[COMMON.loop] = LOOPS.index(self.loop)
        row[COMMON.plant_m] = self.plant_time_constant_s / self.plant_gain
        row[COMMON.plant_k] = self.plant_gain
        for law in self.law_params():
            law.pack(row, dt_s)  # type: ignore[attr-defined]
        return row
