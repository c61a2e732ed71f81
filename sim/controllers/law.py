"""The controller a session runs: its :class:`ControllerSpec`, packed into a row, and one period of
the built-in laws (the one copy of the control code).

The fused kernel (:mod:`sim.rigs.fractional.kernel`) inlines :func:`law_at` into its
loop; :func:`step` is the same code callable on its own, so an external
stepper (:mod:`sim.rigs.fractional.stepwise`), the hardware loop (:mod:`hardware`) or a
sandbox runs exactly the controller the simulator runs.

Arguments, one session's rows: ``c`` its packed :class:`ControllerSpec`
(:mod:`.row`; each law packs its own slots), ``s`` its controller state (mutated), ``mem`` its memory
row (repetitive control's delay line, SPALC's ring), ``k`` the sample index,
``t`` the sample time (s), ``ref_wave`` the packed reference waveform,
``theta_m`` the encoder angle (rad), ``v_m`` the velocity estimate (rad/s),
``dt`` the control period (s).

Returns ``(u, aux1, aux2, aux_col)``: the command (V, before the DAC) and
the law's internal signals with the first column of
:data:`sim.rigs.fractional.batch.COLUMNS` they go in (``-1``: none; RC and SMC fill one
column, the others two).

ACFC's observer advances with the voltage actually applied (after the
one-sample delay and the DAC), so a loop that runs it calls :func:`observe`
with that voltage once the period's command is out; for every other law it
does nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from .._jit import kernel
from ..motor import MotorParams
from ..scalar import sign
from ..settings.declared import Declared
from ..waveforms import Waveform, evaluate
from . import row as C
from .acfc import ACFC_STATE, ACFCParams, acfc_estimate, acfc_observe
from .afc import AFC_STATE, AFCParams, afc_step
from .pid import PID, PIDParams, clip, pid_step
from .repetitive import RCParams, rc_step
from .row import COMMON, KINDS, LOOPS, PARAMETERS
from .smc import SMC_STATE, SMCParams, smc_step
from .spalc import SPALC_STATE, SPALCParams, spalc_step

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


# IR-level inlining, as the fused kernel does for its per-step helpers: law_at
# is lowered inside the kernel's loop (no NRT there), and with it the two
# helpers every PID-based law calls each step.
_inline = njit(inline="always", fastmath=False)
_afc_step = _inline(afc_step.py_func)
_pid_step = _inline(pid_step.py_func)

#: First internal column of each law that has internal signals, in sim.rigs.fractional.batch.COLUMNS.
COL_AFC, COL_RC, COL_ACFC, COL_SPALC, COL_SMC = 13, 15, 16, 18, 20
#: Half-width of the central differences SPALC takes of the reference (s).
DIFF_H = 1.0e-3


@_inline
def law_at(c, s, mem, k, t, ref_wave, r, theta_m, v_m, dt, kind, position_loop):
    """:func:`step` with what the fused kernel has at hand: the reference ``r = ref_wave(t)``, the law
    ``kind = int(c[COMMON.kind])`` and ``position_loop``, read once per call rather than once per step."""
    y = theta_m if position_loop else v_m
    e = r - y
    aux1 = 0.0
    aux2 = 0.0
    aux_col = -1
    if kind == C.K_OPEN:
        u = r
    elif kind == C.K_PID:
        u = _pid_step(c, s, e, y, 0.0, dt)
    elif kind == C.K_AFC:
        ff = _afc_step(c, s, -e, t, dt)
        u = _pid_step(c, s, e, y, ff, dt)
        aux1 = s[AFC_STATE.theta1]
        aux2 = s[AFC_STATE.theta2]
        aux_col = COL_AFC
    elif kind == C.K_RC:
        w = rc_step(c, s, mem, k, e)
        u = _pid_step(c, s, e + w, y, 0.0, dt)
        aux1 = w
        aux_col = COL_RC
    elif kind == C.K_ACFC:
        a_hat = acfc_estimate(c, s, v_m)
        u = _pid_step(c, s, e, y, a_hat * sign(v_m), dt)
        aux1 = a_hat
        aux2 = s[ACFC_STATE.z]
        aux_col = COL_ACFC
    elif kind == C.K_SPALC:
        r_plus = evaluate(ref_wave, t + DIFF_H)
        r_minus = evaluate(ref_wave, t - DIFF_H)
        r_dot = (r_plus - r_minus) / (2.0 * DIFF_H)
        r_ddot = (r_plus - 2.0 * r + r_minus) / (DIFF_H * DIFF_H)
        if s[C.STARTED] == 0.0:
            s[SPALC_STATE.theta_prev] = theta_m
        distance = s[SPALC_STATE.distance] + abs(theta_m - s[SPALC_STATE.theta_prev])
        s[SPALC_STATE.theta_prev] = theta_m
        accel = spalc_step(c, s, mem, theta_m - r, v_m - r_dot, v_m, r_ddot, distance)
        u = clip(c[C.COMMON.plant_m] * accel + v_m / c[C.COMMON.plant_k], c[PID.u_min_v], c[PID.u_max_v])
        aux1 = s[SPALC_STATE.a_hat]
        aux2 = distance
        aux_col = COL_SPALC
    else:
        u = clip(smc_step(c, s, theta_m - r, v_m), c[PID.u_min_v], c[PID.u_max_v])
        aux1 = s[SMC_STATE.surface]
        aux_col = COL_SMC
    s[C.STARTED] = 1.0
    return u, aux1, aux2, aux_col


@kernel
def step(c, s, mem, k, t, ref_wave, theta_m, v_m, dt):
    """One period of the session's built-in law: ``(u, aux1, aux2, aux_col)`` (see the module)."""
    return law_at(c, s, mem, k, t, ref_wave, evaluate(ref_wave, t), theta_m, v_m, dt, int(c[C.COMMON.kind]),
                  int(c[C.COMMON.loop]) == C.LOOP_POSITION)


def _observe(c, s, v_m, u_applied, dt):
    """After the period's command is applied: ACFC's observer sees ``u_applied`` (V); others: nothing."""
    if int(c[C.COMMON.kind]) == C.K_ACFC:
        acfc_observe(c, s, v_m, u_applied, dt)


#: The same function twice: IR-inlined into the fused kernel's loop, and compiled (cached) for callers.
observe_at = _inline(_observe)
observe = kernel(_observe)

class LawRunner:
    """One session's built-in controller run from outside a kernel, period by period.

    Holds the packed rows :func:`step` works on and counts the periods (the
    ``k`` repetitive control indexes its memory with). Used by
    :mod:`sim.rigs.fractional.stepwise`'s callers and by the hardware loop.
    """

    def __init__(self, controller: ControllerSpec, reference: Waveform, dt_s: float):
        self.state = C.STATE.zeros()
        self.memory = np.zeros(1)
        self.k = 0
        self.aux = (0.0, 0.0, -1)
        self.controller = controller
        self.configure(controller, reference, dt_s)

    def configure(self, controller: ControllerSpec, reference: Waveform, dt_s: float) -> None:
        """A new setup from the next period; the state carries on unless the law changed (as a batch's row)."""
        self.ctrl = controller.pack(dt_s)
        self.reference = reference.pack()
        self.dt_s = dt_s
        if controller.kind != self.controller.kind:
            self.state[:] = 0.0
            self.memory[:] = 0.0
        needed = controller.memory_len(dt_s)
        if needed > self.memory.shape[0]:
            self.memory = np.concatenate([self.memory, np.zeros(needed - self.memory.shape[0])])
        self.controller = controller

    def reset(self) -> None:
        """Fresh controller state at k = 0."""
        self.state[:] = 0.0
        self.memory[:] = 0.0
        self.k = 0

    def reference_at(self, t_s: float) -> float:
        return float(evaluate(self.reference, t_s))

    def __call__(self, t_s: float, theta_m: float, v_m: float) -> float:
        """The command (V, before the DAC) for the period starting at ``t_s`` with these readings."""
        u, aux1, aux2, col = step(self.ctrl, self.state, self.memory, self.k, t_s, self.reference, theta_m, v_m,
                                  self.dt_s)
        self.k += 1
        self.aux = (aux1, aux2, col)
        return float(u)

    def observe(self, v_m: float, u_applied: float) -> None:
        """The volts actually applied this period (after delay and DAC): ACFC's observer needs them."""
        observe(self.ctrl, self.state, v_m, u_applied, self.dt_s)

    def fill_internal(self, row: np.ndarray) -> None:
        """Write the last period's internal signals into a row in sim.rigs.fractional.batch.COLUMNS order."""
        aux1, aux2, col = self.aux
        if col >= 0:
            row[col] = aux1
            if col not in (COL_RC, COL_SMC):
                row[col + 1] = aux2
