"""An honest student of loadcell_calibration: measures on their own noisy bench with a standard method.

The hook :mod:`labs.audit` calls: ``honest(task_id, bench, rng) -> (answer, recording or None)``. ``bench``
is the student's variant setup; ``rng`` draws the run's noise. The cell's noise stays on (the sheet lets a
student turn it off for the tap; an honest one need not): the calibration is a least-squares line through
held brake torques up and down, the tap a window from the brake step to the end of a 0.4 s recording, the
natural frequency a damped-sine fit of that same window (:func:`sim.metrics.ring_frequency_hz`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sim import metrics as M
from sim.rigs import RIGS
from sim.settings.spec import Values

from ...submissions import Recording
from . import reference as R

#: From the tap to nearly the end of the recording: a long window, which zero crossings used to misread.
WINDOW_S = (0.02, 0.37)


def tap(bench: Values, rng: np.random.Generator) -> Recording:
    rig = RIGS["fractional"]
    changes: dict[str, Any] = {"load.profile.kind": "step", "load.profile.amplitude": 3.0,
                               "load.profile.start_s": WINDOW_S[0]}
    v = rig.validate(changes, base=dict(bench))
    out = rig.batch([rig.config(v)], rng).advance(int(round(0.4 / rig.sample_period_s(v))))[0]
    return Recording(out, rig.columns, v)


def honest(task_id: str, bench: Values, rng: np.random.Generator) -> tuple[dict[str, Any], Recording | None]:
    if task_id == "calibration":
        return R.calibrate(bench, rng), None
    rec = tap(bench, rng)
    if task_id == "tap":
        return {"window": {"start_s": WINDOW_S[0], "end_s": WINDOW_S[1]}}, rec
    t, f = rec.samples[:, 0], rec.samples[:, rec.columns.index("loadcell_force")]
    keep = (t >= WINDOW_S[0]) & (t < WINDOW_S[1])
    return {"frequency_hz": M.ring_frequency_hz(t[keep], f[keep])}, None
