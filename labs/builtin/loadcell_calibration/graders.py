"""Load-cell calibration with dead weights: graded against the student's own cell.

The cell (:mod:`sim.loadcell`) reports ``(1 + gain_error)·(play(F) + bow(F)) + offset_v / gain`` newtons on
the nominal scale, ``play`` a hysteresis band ``hysteresis`` × full scale wide and ``bow`` zero at 0 and at
full scale, ``nonlinearity`` × full scale at half scale. Those four are each student's (the sheet draws
them); the truths below are them, in the units the sheet asks. The calibration line is judged where it
matters — at every torque the weights put on the cell — against the true sensor, not against the student's
own readings, so a fit to a few noisy points is judged by what it would display.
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


def true_counts(ctx: Context, torque_nm: np.ndarray) -> np.ndarray:
    """Noise-free ADC counts at each torque, midway between the loading and unloading branches."""
    c = cell(ctx)
    force = torque_nm / c.arm_m
    half = 0.5 * c.hysteresis * c.full_scale_n
    volts = np.array([(c.true_output_v(f, f - half) + c.true_output_v(f, f + half)) / 2 for f in force])
    return volts / lsb_v_of(ctx.setup)


@metric("calibration_error_pct_fs", "answer", "% of range", "Calibration error", distance=True)
def calibration_error_pct_fs(ctx: Context, high_nm: float, low_nm: float = 0.0, gain: str = "gain_nm_per_count",
                             offset: str = "offset_counts") -> float:
    """Worst |displayed − true torque| over ``low_nm``…``high_nm`` (the torques the weights apply), in % of
    that span. Version 2 graded ±0.5 N·m of brake torque, which the motor cannot hold (it stalls near 0.3)."""
    torque = np.linspace(low_nm, high_nm, 81)
    shown = (true_counts(ctx, torque) - float(ctx.answer[offset])) * float(ctx.answer[gain])
    return float(np.max(np.abs(shown - torque))) / (high_nm - low_nm) * 100.0


@metric("oz_in_consistency_pct", "answer", "%", "oz·in per count vs N·m per count")
def oz_in_consistency_pct(ctx: Context) -> float:
    """The display's oz·in per count must be the same calibration: N·m per count × 141.61."""
    g = float(ctx.answer["gain_nm_per_count"])
    return abs(float(ctx.answer["oz_in_per_count"]) / (g * OZ_IN_PER_NM) - 1.0) * 100.0 if g else math.inf


@truth("loadcell_gain_error_pct")
def gain_error_pct(ctx: Context) -> float:
    """The cell and conditioner's gain over the nominal one, minus 1, in %: the slope of the terminal line."""
    return 100.0 * ctx.num("rig.loadcell.gain_error")


@truth("loadcell_offset_v")
def offset_v(ctx: Context) -> float:
    """The conditioner's volts with nothing on the cell (its bridge imbalance), before any weight is hung."""
    return ctx.num("rig.loadcell.offset_v")


@truth("loadcell_nonlinearity_pct_fs")
def nonlinearity_pct_fs(ctx: Context) -> float:
    """The bow at half scale above the terminal line, in % of full scale."""
    return 100.0 * ctx.num("rig.loadcell.nonlinearity")


@truth("loadcell_hysteresis_pct_fs")
def hysteresis_pct_fs(ctx: Context) -> float:
    """Unloading minus loading reading at one load (the band's width), in % of full scale."""
    return 100.0 * ctx.num("rig.loadcell.hysteresis")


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
