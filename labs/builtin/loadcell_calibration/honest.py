"""An honest student of loadcell_calibration: measures on their own noisy bench with a standard method.

The hook :mod:`labs.audit` calls: ``honest(task_id, bench, rng) -> (answer, recording or None)``. ``bench``
is the student's variant setup; ``rng`` draws the run's noise. The cell's noise and the 16-bit ADC stay on.
The weights: 0–3 kg up in 0.5 kg steps and back down on one run, each held 0.4 s and read as the mean of
its last 0.3 s (:mod:`.weights`); the calibration a straight line through those readings, the cell's four
numbers a least-squares fit of its model to them. The tap: a window from the brake step to the end of a
0.4 s recording, the natural frequency a damped-sine fit of that same window
(:func:`sim.metrics.ring_frequency_hz`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sim import metrics as M
from sim.rigs import RIGS
from sim.settings import Values

from ...submissions import Recording
from . import reference as R
from . import weights as W

#: From the tap to nearly the end of the recording: a long window, which zero crossings used to misread.
WINDOW_S = (0.02, 0.37)


def tap(bench: Values, rng: np.random.Generator) -> Recording:
    rig = RIGS["fractional"]
    v = rig.validate(R.TAP, base=dict(bench))
    out = rig.batch([rig.config(v)], rng).advance(int(round(0.4 / rig.sample_period_s(v))))[0]
    return Recording(out, rig.columns, v)


def honest(task_id: str, bench: Values, rng: np.random.Generator) -> tuple[dict[str, Any], Recording | None]:
    if task_id == "calibration":
        return W.calibration_answer(bench, W.hang(bench, rng)), None
    if task_id == "cell":
        return W.cell_answer(W.fit_cell(bench, W.hang(bench, rng))), None
    if task_id not in ("tap", "natural_frequency"):
        raise KeyError(task_id)
    rec = tap(bench, rng)
    if task_id == "tap":
        return {"window": {"start_s": WINDOW_S[0], "end_s": WINDOW_S[1]}}, rec
    t, f = rec.samples[:, 0], rec.samples[:, rec.columns.index("loadcell_force")]
    keep = (t >= WINDOW_S[0]) & (t < WINDOW_S[1])
    return {"frequency_hz": M.ring_frequency_hz(t[keep], f[keep])}, None
