"""Load-cell calibration: graded against the student's true sensor over its whole range.

A calibration is a line, counts → N·m. Its error is measured where it
matters — at every torque the cell can see — against the true sensor
(gain error, offset, bow and hysteresis band included), not against the
student's own data, so a fit to a few noisy points is judged by what it
would display.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from sim import metrics as M
from sim.loadcell import LoadCellParams
from sim.settings import Value, number, whole

from ...metrics import Context, metric, truth

#: One N·m is this many ounce-inches (1 N·m = 141.6119 oz·in): the display's unit.
OZ_IN_PER_NM = 141.61193227806


def cell(ctx: Context) -> LoadCellParams:
    def n(name: str) -> float:
        return ctx.num(f"rig.loadcell.{name}")

    return LoadCellParams(arm_m=n("arm_m"), full_scale_n=n("full_scale_n"),
                          conditioner_v_per_n=n("conditioner_v_per_n"), gain_error=n("gain_error"),
                          offset_v=n("offset_v"), nonlinearity=n("nonlinearity"), hysteresis=n("hysteresis"))


def lsb_v(ctx: Context) -> float:
    return lsb_v_of(ctx.setup)


def true_counts(ctx: Context, torque_nm: np.ndarray) -> np.ndarray:
    """Noise-free ADC counts at each torque, both ways round the hysteresis band (mean of the two)."""
    c = cell(ctx)
    force = torque_nm / c.arm_m
    half = 0.5 * c.hysteresis * c.full_scale_n
    volts = np.array([(c.true_output_v(f, f - half) + c.true_output_v(f, f + half)) / 2 for f in force])
    return volts / lsb_v(ctx)


@metric("calibration_error_pct_fs", "answer", "% of range", "Calibration error", distance=True)
def calibration_error_pct_fs(ctx: Context, range_nm: float = 0.5, gain: str = "gain_nm_per_count",
                             offset: str = "offset_counts") -> float:
    """Worst |displayed − true torque| over the ±``range_nm`` the brake can apply, in % of that range."""
    full_nm = range_nm
    torque = np.linspace(-full_nm, full_nm, 81)
    shown = (true_counts(ctx, torque) - float(ctx.answer[offset])) * float(ctx.answer[gain])
    return float(np.max(np.abs(shown - torque))) / full_nm * 100.0


@metric("oz_in_consistency_pct", "answer", "%", "oz·in per count vs N·m per count")
def oz_in_consistency_pct(ctx: Context) -> float:
    """The display's oz·in per count must be the same calibration: N·m per count × 141.61."""
    g = float(ctx.answer["gain_nm_per_count"])
    return abs(float(ctx.answer["oz_in_per_count"]) / (g * OZ_IN_PER_NM) - 1.0) * 100.0 if g else math.inf


@truth("damped_natural_frequency")
def damped_natural_frequency(ctx: Context) -> float:
    """f_n √(1 − ζ²) of the bare housing (the damper off, as the tap test is run)."""
    zeta = ctx.num("rig.loadcell.damping_ratio_without_damper")
    return ctx.num("rig.loadcell.natural_frequency_hz") * math.sqrt(1.0 - zeta * zeta)


@metric("ring_frequency_hz", "recording", "Hz", "Ring frequency")
def ring_frequency_hz(ctx: Context) -> float:
    """The ringing's frequency in the window: its spectral peak, refined by a damped-sine fit
    (:func:`sim.metrics.ring_frequency_hz`). Version 1 counted zero crossings of the raw force, which read
    the cell's noise once the ring had decayed: a 0.35 s window from the tap came out 12–50 % high."""
    tr = ctx.run()
    return M.ring_frequency_hz(tr["t"], tr["loadcell_force"])


def lsb_v_of(values: Mapping[str, Value]) -> float:
    """One ADC code of the load-cell channel in volts: 2·range / 2^bits."""
    return 2 * number(values, "rig.daq.loadcell_range_v") / 2 ** whole(values, "rig.daq.bits")
