"""The instructor's procedure: dead weights up to 3 kg and back, each read settled, a least-squares fit.

The reference reads a quiet bench (the cell's noise and the ADC's quantisation off) so that its answer is
the cell's own to the fit's rounding; the honest student (:mod:`.honest`) does the same on the noisy one.
"""

from __future__ import annotations

from functools import cache
from typing import Any

import numpy as np

from sim.rigs import RIGS
from sim.settings import Values

from ... import builtin_sheet
from ...metrics import Context
from ...submissions import Recording
from ...variants import VariantSource, variant_setup
from . import graders as G
from . import weights as W

#: From the tap to nearly the recording's end: the window the issue's students chose (0.35 s).
TAP_WINDOW = (0.02, 0.37)
#: The tap: a brake step on the bare housing (the damper off).
TAP: dict[str, Any] = {"load.profile.kind": "step", "load.profile.amplitude": 3.0, "load.profile.start_s": 0.02,
                       "rig.loadcell.damper": False}
QUIET: dict[str, Any] = {"rig.loadcell.noise_n": 0.0, "rig.daq.enabled": False}


def _run(values: Values, changes: dict, duration_s: float, rng: np.random.Generator | None = None) -> np.ndarray:
    rig = RIGS["fractional"]
    v = rig.validate(changes, base=values)
    rng = rng if rng is not None else np.random.default_rng(0)
    return rig.batch([rig.config(v)], rng).advance(int(round(duration_s / rig.sample_period_s(v))))[0]


def readings(values: Values) -> W.Readings:
    return W.hang(values, np.random.default_rng(0), QUIET)


@cache
def _readings_of(student: str) -> tuple[Values, W.Readings]:
    """One student's quiet readings (the offline variant): both weight tasks and the audit share them."""
    values = variant_setup(builtin_sheet("loadcell_calibration"), student)
    return values, readings(values)


def _weighed(student: str, source: VariantSource | None) -> tuple[Values, W.Readings]:
    if source is None:
        return _readings_of(student)
    values = variant_setup(builtin_sheet("loadcell_calibration"), student, source)
    return values, readings(values)


def tap_recording(values: Values, quiet: bool = True) -> Recording:
    """A brake step that makes the bare housing ring; ``quiet`` turns the cell's noise off, as the sheet allows."""
    rig = RIGS["fractional"]
    changes = {**TAP, "rig.loadcell.noise_n": 0.0} if quiet else dict(TAP)
    out = _run(values, changes, 0.4)
    return Recording(out, rig.columns, rig.validate(changes, base=values))


def answer(task_id: str, student: str, source: VariantSource | None = None) -> dict[str, Any]:
    if task_id == "calibration":
        return W.calibration_answer(*_weighed(student, source))
    if task_id == "cell":
        values, r = _weighed(student, source)
        return W.cell_answer(W.fit_cell(values, r))
    values = variant_setup(builtin_sheet("loadcell_calibration"), student, source)
    if task_id == "tap":
        return {"window": {"start_s": TAP_WINDOW[0], "end_s": TAP_WINDOW[1]}}
    rec = tap_recording(values)
    t, f = rec.samples[:, 0], rec.samples[:, rig_col("loadcell_force")]
    keep = (t >= TAP_WINDOW[0]) & (t < TAP_WINDOW[1])
    from sim.trace import Trace

    ctx = Context(values, Trace({"t": t[keep], "loadcell_force": f[keep]}))
    return {"frequency_hz": G.ring_frequency_hz(ctx)}


def rig_col(name: str) -> int:
    return RIGS["fractional"].columns.index(name)


def recording(task_id: str, student: str, source: VariantSource | None = None) -> Recording | None:
    if task_id != "tap":
        return None
    return tap_recording(variant_setup(builtin_sheet("loadcell_calibration"), student, source))
