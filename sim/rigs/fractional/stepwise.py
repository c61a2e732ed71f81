"""The fractional rig stepped one control period at a time, the controller outside.

:class:`FractionalStepper` holds the same rows as :class:`sim.rigs.fractional.batch.FractionalBatch`
and runs the same compiled parts of its kernel (:mod:`sim.rigs.fractional.kernel`'s
``sense``, ``dac_out``, ``plant_period``, ``record``), split where the
controller sits: :meth:`~FractionalStepper.sense` gives what the instruments
read at the start of the period, :meth:`~FractionalStepper.actuate` takes the
controller's volts and steps the plant. Fed the built-in law
(:func:`sim.controllers.law.step`, then :func:`~sim.controllers.law.observe`
with the applied volts), it reproduces the fused kernel's trace bit for bit
(tests/sim/test_stepwise.py).

Per period: ``sense()`` (optional, and idempotent until the next ``actuate``)
then ``actuate(u)``. Sensor noise is drawn in ``sense``, one pair a period as
in the kernel, so the noise stream is the seed's whatever the caller does.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..._jit import kernel
from ...controllers import row as C
from ...noise import normal_pair
from ...waveforms import evaluate
from . import kernel as K
from . import params as R
from .batch import COLUMNS, FractionalBatch, SessionConfig
from .brake import MODE_PHYSICAL
from .loads import L_PEND_GAIN, L_SP_AMP, L_SP_OFFSET

#: What :meth:`FractionalStepper.sense` gives, one column each, SI: t (s), reference (loop unit:
#: rad/s or rad), theta_m (rad, encoder), tach_v (rad/s, tachometer through the DAQ), omega_m (rad/s,
#: the configured velocity estimate), force_m (N, load cell through the DAQ at the nominal gain).
SENSE_COLUMNS = ("t", "reference", "theta_m", "tach_v", "omega_m", "force_m")
_S_T, _S_R, _S_THETA, _S_TACH, _S_OMEGA, _S_FORCE = range(len(SENSE_COLUMNS))


@kernel
def _sense_rows(rig, waves, x_all, hist, rng, pending, sensed):
    for i in range(x_all.shape[0]):
        if pending[i]:
            continue
        x = x_all[i]
        if x[K.X_FAULT] != 0.0:
            sensed[i, :] = np.nan
            continue
        p = rig[i]
        t = x[K.X_T]
        k = int(x[K.X_K])
        z_tach = 0.0
        z_lc = 0.0
        if p[R.R_TACH_NOISE] != 0.0 or p[R.R_LC_NOISE] != 0.0:
            rng[i], z_tach, z_lc = normal_pair(rng[i])
        lc_shaped = p[R.R_LC_HYST] != 0.0 or p[R.R_LC_NONLIN] != 0.0
        lc_off_gain = p[R.R_LC_SCALE] != 1.0 or p[R.R_LC_OFFSET] != 0.0
        theta_m, tach_v, v_m, force_m = K.sense(p, x, hist, i, k, z_tach, z_lc, lc_shaped, lc_off_gain,
                                                p[R.R_DAQ_BITS], p[R.R_DAQ_ON] != 0.0, p[R.R_TACH_NOISE],
                                                p[R.R_LC_NOISE])
        row = sensed[i]
        row[_S_T] = t
        row[_S_R] = evaluate(waves[i, 0], t)
        row[_S_THETA] = theta_m
        row[_S_TACH] = tach_v
        row[_S_OMEGA] = v_m
        row[_S_FORCE] = force_m
        pending[i] = True


@kernel
def _actuate_rows(rig, ctrl, waves, loads, x_all, u, coil_v, pending, sensed, out):
    for i in range(x_all.shape[0]):
        x = x_all[i]
        o = out[i]
        pending[i] = False
        if x[K.X_FAULT] != 0.0:
            o[:] = np.nan
            continue
        if not math.isfinite(u[i]):
            x[K.X_FAULT] = 1.0
            o[:] = np.nan
            continue
        p = rig[i]
        lrow = loads[i]
        row = sensed[i]
        t, r, theta_m, v_m = row[_S_T], row[_S_R], row[_S_THETA], row[_S_OMEGA]
        k = int(x[K.X_K])
        state_terms = lrow[L_SP_OFFSET] != 0.0 or lrow[L_SP_AMP] != 0.0 or lrow[L_PEND_GAIN] != 0.0
        physical = int(p[R.R_BRAKE_MODE]) == MODE_PHYSICAL
        u_out = K.dac_out(x, u[i], p[R.R_DELAY] != 0.0, p[R.R_DAC_RANGE], p[R.R_DAQ_BITS], p[R.R_DAQ_ON] != 0.0)
        on_rotor = K.plant_period(p, x, lrow, waves[i, 1], t, k, u_out, theta_m, v_m, state_terms, physical,
                                  p[R.R_AMP_LIMIT], coil_v[i])
        y = theta_m if int(ctrl[i, C.COMMON.loop]) == C.LOOP_POSITION else v_m
        K.record(p, x, o, t, r, theta_m, v_m, u_out, r - y, on_rotor, row[_S_FORCE])


class FractionalStepper:
    """Rows of the fractional rig, one control period at a time, the controller supplied from outside.

    ``configs`` and ``rng`` as for :class:`~sim.rigs.fractional.batch.FractionalBatch`: the
    same seed gives the same sensor noise. Each row's ``controller`` is read for
    its loop (the ``error`` column) and its one-sample delay only; the law runs
    wherever the caller runs it.
    """

    def __init__(self, configs: Sequence[SessionConfig], rng: np.random.Generator):
        self._rows = FractionalBatch(configs, rng)
        n = self._rows.n_sessions
        self._pending = np.zeros(n, dtype=np.bool_)
        self._sensed = np.zeros((n, len(SENSE_COLUMNS)))
        self._no_coil = np.full(n, -1.0)

    @property
    def n_sessions(self) -> int:
        return self._rows.n_sessions

    @property
    def configs(self) -> list[SessionConfig]:
        return self._rows.configs

    def configure(self, i: int, config: SessionConfig) -> None:
        """Row ``i`` takes a new setup from the next period on; its state carries on."""
        self._rows.configure(i, config)

    def reset(self, i: int) -> None:
        """Row ``i`` back at rest at t = 0 (a sensed but unactuated period is dropped)."""
        self._rows.reset(i)
        self._pending[i] = False

    def sense(self) -> np.ndarray:
        """(rows, len(SENSE_COLUMNS)) what the instruments give at the start of this period, SI, after
        encoder/DAQ quantisation and sensor noise, exactly as the fused kernel computes them.
        A faulted row reads NaN. Calling it again before :meth:`actuate` returns the same readings."""
        b = self._rows
        _sense_rows(b.rig, b.waves, b.state, b.history, b.rng_state, self._pending, self._sensed)
        return self._sensed.copy()

    def actuate(self, u_v: np.ndarray, coil_v: np.ndarray | None = None) -> np.ndarray:
        """Apply controller outputs ``u_v`` (V, one per row; non-finite → the row faults) through the
        one-sample delay if configured, DAC clip/quantisation and amplifier limit, step the plant one
        period; return (rows, len(COLUMNS)) rows in sim.rigs.fractional.batch.COLUMNS order (the same row the
        fused kernel would record, controller-internal columns 0; a faulted row is NaN).

        ``coil_v`` (V, ≥ 0 per row, or ``None``): drive the brake coil with this voltage through the
        physical brake instead of realising the row's load (a board whose brake amplifier is commanded
        from outside, as :mod:`hardware.emulator` is); a negative entry keeps that row's load.
        """
        u = np.ascontiguousarray(u_v, dtype=np.float64).reshape(self.n_sessions)
        coil = self._no_coil if coil_v is None else np.ascontiguousarray(coil_v, dtype=np.float64).reshape(
            self.n_sessions)
        if not self._pending.all():
            self.sense()
        b = self._rows
        out = np.empty((self.n_sessions, len(COLUMNS)))
        _actuate_rows(b.rig, b.ctrl, b.waves, b.loads, b.state, u, coil, self._pending, self._sensed, out)
        return out

    def faulted(self) -> np.ndarray:
        """Rows frozen because their state stopped being finite or their command was not."""
        return self._rows.faulted()


__all__ = ["SENSE_COLUMNS", "FractionalStepper"]
