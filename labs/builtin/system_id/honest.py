"""An honest student of system_id: measures on a bench-like run and identifies with a standard method.

The hook :mod:`labs.audit` calls for every lab that has one::

    honest(task_id, bench, rng) -> (answer, recording or None)

``bench`` is the student's variant setup (``labs.variant_setup(sheet, student)``): what their bench runs
with. ``rng`` draws the run's noise, so each simulated student sees a different noise realisation, as two
students on two benches would. The student never reads a hidden value from ``bench``; they run the rig on
it, with its noise and quantisation as the sheet leaves them, and compute from the samples.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sim.rigs import RIGS
from sim.settings import Values, number
from sim.trace import Trace

from ...submissions import Recording

#: A 3 V step: about half the DAC's range, the whole speed range well clear of the tachometer's noise.
STEP_V = 3.0
STEP_AT_S = 0.5
#: Seven time constants of the slowest motor of the sheet's range (τ up to 2 s) after the step: the last
#: second's mean is then within 0.1 % of the final speed.
RUN_S = 16.5


def bench_run(bench: Values, changes: dict[str, Any], duration_s: float, rng: np.random.Generator) -> Trace:
    """One run of the student's bench with ``changes``, with its noise from ``rng``."""
    rig = RIGS["fractional"]
    v = rig.validate(changes, base=dict(bench))
    out = rig.batch([rig.config(v)], rng).advance(int(round(duration_s / rig.sample_period_s(v))))
    return Trace.from_array(rig.columns, out[0])


def identify_motor(bench: Values, rng: np.random.Generator) -> tuple[float, float]:
    """K from the steady mean over the volts; τ from a log-linear fit of the rise.

    The fit uses ln(1 − ω/ω∞) between 20 % and 80 % of the rise, where the noise is a small part of the
    distance to the final speed: its slope is −1/τ whatever the tachometer's small lag adds as a delay,
    which a single 63 % crossing of a noisy trace would not separate.
    """
    tr = bench_run(bench, {"reference.kind": "step", "reference.amplitude": STEP_V,
                           "reference.start_s": STEP_AT_S}, RUN_S, rng)
    t, w = tr["t"], tr["velocity"]
    steady = float(np.mean(w[t > RUN_S - 1.0]))
    frac = w / steady
    rise = (t > STEP_AT_S) & (frac > 0.2) & (frac < 0.8)
    slope, _ = np.polyfit(t[rise], np.log(1.0 - frac[rise]), 1)
    return steady / STEP_V, float(-1.0 / slope)


def identify_brake(bench: Values, rng: np.random.Generator) -> float:
    """Torque on the load cell (mean force × arm) over the mean coil current, with a steady brake load."""
    tr = bench_run(bench, {"reference.kind": "constant", "reference.amplitude": 6.0, "load.profile.offset": 2.0},
                   3.0, rng)
    late = tr["t"] > 2.0
    arm = number(bench, "rig.loadcell.arm_m")
    return float(np.mean(tr["loadcell_force"][late]) * arm / np.mean(tr["coil_current"][late]))


def honest(task_id: str, bench: Values, rng: np.random.Generator) -> tuple[dict[str, Any], Recording | None]:
    if task_id == "motor":
        k, tau = identify_motor(bench, rng)
        return {"K": k, "tau": tau}, None
    if task_id == "brake":
        return {"k_brake": identify_brake(bench, rng)}, None
    raise KeyError(task_id)
