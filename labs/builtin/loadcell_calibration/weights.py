"""Dead weights on the calibration arm, as a student hangs them: the readings, and a least-squares fit of them.

Shaft held (motor off, no brake load), the damper on: masses hung on the arm loading up to 3 kg and back
down, each left until the housing has settled, the load cell's reading averaged. The fit is linear in its
four unknowns, the cell's model (:mod:`sim.loadcell`) in the newtons the uncalibrated display shows:

    R = V₀/g + (1 + e)·F + (1 + e)·4b·F·(1 − F/F_fs) + (1 + e)·s·h/2

with F = m·g₀·L / r the force the weight puts on the cell, s = −1 loading, +1 unloading and 0 for the
first reading of the untouched cell, e the gain error, V₀ the offset, b the bow and h the band.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from sim.loadcell import STANDARD_GRAVITY_M_S2
from sim.rigs import RIGS
from sim.settings import Values, number

from . import graders as G

#: Up to 3 kg: 4.41 N·m on the 0.15 m arm, 99 % of the cell's 44.5 N. The ADC clips above about 3.4 kg
#: (5 V at 0.1 V/N), sooner with a cell that reads high; a sudden hang overshoots, so each is read settled.
UP_KG = (0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0)
DOWN_KG = (2.5, 2.0, 1.5, 1.0, 0.5, 0.0)
MASSES_KG = UP_KG + DOWN_KG
#: Each weight hangs this long; the first ``SETTLE_S`` are dropped (a critically damped housing at 40 Hz, the
#: sheet's slowest, is within 10⁻⁵ of its reading after 57 ms).
HOLD_S = 0.4
SETTLE_S = 0.1
#: The bench for the weights: motor off, the brake unloaded, the damper on.
BENCH: dict[str, Any] = {"controller.kind": "open_loop", "reference.kind": "constant", "reference.amplitude": 0.0,
                         "load.profile.kind": "constant", "load.profile.offset": 0.0, "rig.loadcell.damper": True}


@dataclass(frozen=True)
class Readings:
    """The settled mean reading (N, the nominal scale) with each mass of ``masses_kg`` hung in turn."""

    masses_kg: tuple[float, ...]
    force_n: np.ndarray
    #: −1 loading, +1 unloading, 0 the untouched cell's first reading.
    branch: np.ndarray


def hang(bench: Values, rng: np.random.Generator, changes: dict[str, Any] | None = None,
         masses_kg: tuple[float, ...] = MASSES_KG) -> Readings:
    """Hang ``masses_kg`` in turn on one run of the bench (the weights changed live, the state kept)."""
    rig = RIGS["fractional"]
    v = rig.validate({**BENCH, **(changes or {})}, base=dict(bench))
    batch = rig.batch([rig.config(v)], rng)
    dt = rig.sample_period_s(v)
    n, skip = int(round(HOLD_S / dt)), int(round(SETTLE_S / dt))
    col = rig.columns.index("loadcell_force")
    means = []
    for m in masses_kg:
        batch.configure(0, rig.config(rig.validate({"rig.calibration.mass_kg": m}, base=v)))
        means.append(float(np.mean(batch.advance(n)[0, skip:, col])))
    peak = int(np.argmax(masses_kg))
    branch = np.array([0.0 if i == 0 else -1.0 if i <= peak else 1.0 for i in range(len(masses_kg))])
    return Readings(tuple(masses_kg), np.array(means), branch)


def cell_force_n(bench: Values, masses_kg: tuple[float, ...]) -> np.ndarray:
    """m·g₀·L / r: the force each weight puts on the cell (the arm and the cell's lever are on the bench)."""
    torque = np.asarray(masses_kg) * STANDARD_GRAVITY_M_S2 * number(bench, "rig.calibration.arm_m")
    return torque / number(bench, "rig.loadcell.arm_m")


@dataclass(frozen=True)
class CellFit:
    gain_error: float
    offset_v: float
    nonlinearity: float
    hysteresis: float


def fit_cell(bench: Values, r: Readings) -> CellFit:
    """The model's four unknowns by linear least squares over every reading, up and down."""
    f = cell_force_n(bench, r.masses_kg)
    fs = number(bench, "rig.loadcell.full_scale_n")
    basis = np.column_stack([np.ones_like(f), f, f * (1.0 - f / fs), r.branch / 2.0])
    (a, b, c, d), *_ = np.linalg.lstsq(basis, r.force_n, rcond=None)
    return CellFit(gain_error=float(b - 1.0), offset_v=float(a * number(bench, "rig.loadcell.conditioner_v_per_n")),
                   nonlinearity=float(c / (4.0 * b)), hysteresis=float(d / b / fs))


def cell_answer(fit: CellFit) -> dict[str, float]:
    """The answer in the sheet's units: % and % of full scale at the boundary."""
    return {"gain_error_pct": 100.0 * fit.gain_error, "offset_v": fit.offset_v,
            "nonlinearity_pct_fs": 100.0 * fit.nonlinearity, "hysteresis_pct_fs": 100.0 * fit.hysteresis}


def calibration_answer(bench: Values, r: Readings) -> dict[str, float]:
    """A straight line through every reading, torque on the housing against raw ADC counts."""
    counts = r.force_n * number(bench, "rig.loadcell.conditioner_v_per_n") / G.lsb_v_of(bench)
    torque = cell_force_n(bench, r.masses_kg) * number(bench, "rig.loadcell.arm_m")
    slope, intercept = np.polyfit(counts, torque, 1)
    return {"gain_nm_per_count": float(slope), "offset_counts": float(-intercept / slope),
            "oz_in_per_count": float(slope * G.OZ_IN_PER_NM)}
