"""The instructor's procedure: known brake torques up and down, counts read, a least-squares line."""

from __future__ import annotations

from typing import Any

import numpy as np

from sim.rigs import RIGS
from sim.settings import Values, number

from ... import builtin_sheet
from ...submissions import Recording
from ...variants import VariantSource, variant_setup
from . import graders as G

#: From the tap to nearly the recording's end: the window the issue's students chose (0.35 s).
TAP_WINDOW = (0.02, 0.37)


def _run(values: Values, changes: dict, duration_s: float, rng: np.random.Generator | None = None) -> np.ndarray:
    rig = RIGS["fractional"]
    v = rig.validate(changes, base=values)
    rng = rng if rng is not None else np.random.default_rng(0)
    return rig.batch([rig.config(v)], rng).advance(int(round(duration_s / 1e-4)))[0]


def calibrate(values: Values, rng: np.random.Generator | None = None) -> dict[str, float]:
    rig = RIGS["fractional"]
    volts = [-20.0, -10.0, 0.0, 10.0, 20.0, 10.0, 0.0, -10.0, -20.0]
    points = [(0.2 * i + 0.15, v) for i, v in enumerate(volts)]  # brake held 0.2 s at each level
    out = _run(values, {"load.profile.kind": "table", "load.profile.points": [[t - 0.15, v] for t, v in points],
                        "rig.loadcell.damper": True}, 0.2 * len(volts), rng)
    t = out[:, rig.columns.index("t")]
    counts = out[:, rig.columns.index("loadcell_force")] * number(values, "rig.loadcell.conditioner_v_per_n") \
        / G.lsb_v_of(values)
    torque = out[:, rig.columns.index("brake_torque")]
    settled = ((t % 0.2) > 0.12)
    slope, intercept = np.polyfit(counts[settled], torque[settled], 1)
    return {"gain_nm_per_count": float(slope), "offset_counts": float(-intercept / slope),
            "oz_in_per_count": float(slope * G.OZ_IN_PER_NM)}


def tap_recording(values: Values, quiet: bool = True) -> Recording:
    """A brake step that makes the bare housing ring; ``quiet`` turns the cell's noise off, as the sheet allows."""
    rig = RIGS["fractional"]
    changes: dict[str, Any] = {"load.profile.kind": "step", "load.profile.amplitude": 3.0,
                               "load.profile.start_s": 0.02}
    if quiet:
        changes["rig.loadcell.noise_n"] = 0.0
    out = _run(values, changes, 0.4)
    return Recording(out, rig.columns, rig.validate(changes, base=values))


def answer(task_id: str, student: str, source: VariantSource | None = None) -> dict[str, Any]:
    values = variant_setup(builtin_sheet("loadcell_calibration"), student, source)
    if task_id == "calibration":
        return calibrate(values)
    if task_id == "tap":
        return {"window": {"start_s": TAP_WINDOW[0], "end_s": TAP_WINDOW[1]}}
    rec = tap_recording(values)
    t, f = rec.samples[:, 0], rec.samples[:, rig_col("loadcell_force")]
    keep = (t >= TAP_WINDOW[0]) & (t < TAP_WINDOW[1])
    from sim.trace import Trace

    from ...metrics import Context
    ctx = Context(values, Trace({"t": t[keep], "loadcell_force": f[keep]}))
    return {"frequency_hz": G.ring_frequency_hz(ctx)}


def rig_col(name: str) -> int:
    return RIGS["fractional"].columns.index(name)


def recording(task_id: str, student: str, source: VariantSource | None = None) -> Recording | None:
    if task_id != "tap":
        return None
    return tap_recording(variant_setup(builtin_sheet("loadcell_calibration"), student, source))
