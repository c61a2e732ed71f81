"""An honest student of sampling: works each task as the sheet's text says, from what their bench shows.

The hook :mod:`labs.audit` calls (see ``labs/builtin/system_id/honest.py`` for its contract)::

    honest(task_id, bench, rng) -> (answer, recording or None)

Task 1 is measured: the lab's PI step is run on the bench, with its tachometer noise and ADC, at longer
and longer control periods — doubling until the overshoot is past the spec, then halving the gap — and the
overshoot read from the recorded velocity against the 0.4 rad/s step, as a student reads it off the plot.
Tasks 2–4 are worked from the bench's visible settings with the textbook formulas the sheet points to
(the folding of a sampled sine, one encoder count over the difference window, one ADC code through the
conditioner and the arm): an honest student computes them, and the bench tells them every input.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sim import metrics as M
from sim.rigs import RIGS
from sim.settings.spec import Values, number, whole

from ...submissions import Recording

KP, KI, STEP_RAD_S = 20.0, 60.0, 0.4
#: The step 0.2 s into the run, as the bench's reference starts it: the loop at rest first.
STEP_AT_S = 0.2
RUN_S = 3.0
OVERSHOOT_MAX_PCT = 20.0
#: Stop the search when the bracket is 3 % wide: a fifth of the answer's 15 % tolerance.
BRACKET = 1.03


def bench_overshoot(bench: Values, period_s: float, rng: np.random.Generator) -> float:
    """Overshoot (%) of the lab's PI step at ``period_s`` on the bench, noise and all; inf if it runs away."""
    rig = RIGS["fractional"]
    v = rig.validate({"rig.sample_period_s": period_s, "controller.kind": "pid", "controller.loop": "velocity",
                      "controller.pid.kp": KP, "controller.pid.ki": KI, "controller.pid.kd": 0.0,
                      "reference.kind": "step", "reference.amplitude": STEP_RAD_S,
                      "reference.start_s": STEP_AT_S}, base=dict(bench))
    out = rig.batch([rig.config(v)], rng).advance(int(round(RUN_S / period_s)))[0]
    t, w = out[:, rig.columns.index("t")], out[:, rig.columns.index("velocity")]
    if not np.all(np.isfinite(w)):
        return math.inf
    after = t >= STEP_AT_S
    return M.step_info(t[after], w[after], STEP_RAD_S).overshoot_pct


def longest_period(bench: Values, rng: np.random.Generator) -> float:
    """Double the period from 1 ms until the step overshoots past the spec, then bisect (geometrically)."""
    good, bad = 1e-3, 2e-3
    while bad < 0.3 and bench_overshoot(bench, bad, rng) <= OVERSHOOT_MAX_PCT:
        good, bad = bad, bad * 2.0
    if bad >= 0.3:
        return good
    while bad / good > BRACKET:
        mid = math.sqrt(good * bad)
        if bench_overshoot(bench, mid, rng) <= OVERSHOOT_MAX_PCT:
            good = mid
        else:
            bad = mid
    return good


def honest(task_id: str, bench: Values, rng: np.random.Generator) -> tuple[dict[str, Any], Recording | None]:
    if task_id == "longest_period":
        return {"period_s": longest_period(bench, rng)}, None
    if task_id == "alias":
        # A sampled sine folds to its distance from the nearest multiple of the sampling rate: the bench's own,
        # 1 / its control period (drawn per student since version 3; the bench shows it).
        f, fs = 900.0, 1.0 / number(bench, "rig.sample_period_s")
        return {"alias_hz": abs(f - round(f / fs) * fs)}, None
    if task_id == "encoder_velocity":
        counts = whole(bench, "rig.encoder.lines") * whole(bench, "rig.encoder.quadrature")
        window = whole(bench, "rig.velocity_window")
        return {"resolution_rad_s": 2 * math.pi / (counts * window * number(bench, "rig.sample_period_s"))}, None
    if task_id == "adc_bits":
        lsb_v = 2 * number(bench, "rig.daq.loadcell_range_v") / 2 ** whole(bench, "rig.daq.bits")
        return {"lsb_nm": lsb_v / number(bench, "rig.loadcell.conditioner_v_per_n")
                * number(bench, "rig.loadcell.arm_m")}, None
    raise KeyError(task_id)
