"""The instructor's solution: identify from step tests run on the student's own bench, as a student would."""

from __future__ import annotations

from typing import Any

import numpy as np

from sim.rigs import RIGS
from sim.settings import number
from sim.trace import Trace

from ... import builtin_sheet
from ...variants import VariantSource, variant_setup

STEP_V = 3.0


def _run(values: dict, changes: dict, duration_s: float) -> Trace:
    rig = RIGS["fractional"]
    v = rig.validate(changes, base=values)
    out = rig.batch([rig.config(v)], np.random.default_rng(0)).advance(int(duration_s / 1e-3))
    return Trace.from_array(rig.columns, out[0])


def identify_motor(values: dict) -> tuple[float, float]:
    """K = steady speed / volts; τ = time to 63.2 % of it (the first-order step's definition)."""
    # 16 s: the steady speed read from 14 s on is 6.75 τ after the step on the slowest motor (τ 2 s).
    tr = _run(values, {"reference.kind": "step", "reference.amplitude": STEP_V, "reference.start_s": 0.5}, 16.5)
    t, w = tr["t"], tr["velocity"]
    steady = float(np.mean(w[t > 14.0]))
    after = t >= 0.5
    crossing = t[after][np.argmax(w[after] >= 0.632 * steady)]
    return steady / STEP_V, float(crossing - 0.5)


def identify_brake(values: dict) -> float:
    """Torque on the load cell (force × arm) over the coil current, at a steady load."""
    tr = _run(values, {"reference.kind": "constant", "reference.amplitude": 6.0, "load.profile.offset": 2.0}, 3.0)
    late = tr["t"] > 2.0
    arm = number(values, "rig.loadcell.arm_m")
    return float(np.mean(tr["loadcell_force"][late]) * arm / np.mean(tr["coil_current"][late]))


def answer(task_id: str, student: str, source: VariantSource | None = None) -> dict[str, Any]:
    values = variant_setup(builtin_sheet("system_id"), student, source)
    if task_id == "motor":
        k, tau = identify_motor(values)
        return {"K": k, "tau": tau}
    return {"k_brake": identify_brake(values)}
