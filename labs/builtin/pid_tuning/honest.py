"""An honest student of pid_tuning: the hook :mod:`labs.audit` calls, ``honest(task_id, bench, rng, specs=...)``.

They read their specs on the task, identify their own motor on their bench, design by pole placement on
that model, try the design on the task's visible scenario of their bench and correct it twice, as a
student with a live session does (:mod:`.work`, the same steps as the reference, from what *they*
measured). Identification is the closed-loop step of a P controller (the lab fixes the PID, so there is
no open-loop run): with Kp₀ the loop settles at ``y∞ = r·K·Kp₀/(1 + K·Kp₀)``, which gives K, and rises
with the time constant ``τ/(1 + K·Kp₀)``, which gives τ.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from sim.rigs import RIGS
from sim.settings import Values, number
from sim.trace import Trace

from ...submissions import Recording
from . import design as D
from .reference import design

#: A P loop of Kp₀ = 1 on a 3 rad/s step: 3 V at the start, well inside the DAC's 10 V, so the rise is the
#: linear loop's; it settles at about 1.8 rad/s, 180 tachometer codes.
KP0, STEP_RAD_S, STEP_AT_S, RUN_S = 1.0, 3.0, 0.5, 3.5
#: Three corrections after trying the first design on the bench, each try run three times and its overshoot
#: and rise averaged: one run's peak reads the tachometer's noise and its 0.5-point codes as well.
ROUNDS, REPEATS = 3, 3


def identify(bench: Values, rng: np.random.Generator) -> tuple[float, float, float]:
    """(K, τ, the tachometer's noise per sample) from the P loop's step on the bench.

    τ from a log-linear fit of ln(1 − y/y∞) between 20 % and 80 % of the rise (its slope is −(1 + K·Kp₀)/τ,
    whatever the tachometer's lag adds as a delay); the noise from the settled second's sample-to-sample
    differences (√2 σ for white noise).
    """
    rig = RIGS["fractional"]
    v = rig.validate({"controller.loop": "velocity", "controller.pid.kp": KP0, "controller.pid.ki": 0.0,
                      "controller.pid.kd": 0.0, "reference.kind": "step", "reference.amplitude": STEP_RAD_S,
                      "reference.start_s": STEP_AT_S}, base=dict(bench))
    out = rig.batch([rig.config(v)], rng).advance(int(round(RUN_S / rig.sample_period_s(v))))
    tr = Trace.from_array(rig.columns, out[0])
    t, y = tr["t"], tr["velocity"]
    late = t > RUN_S - 1.0
    steady = float(np.mean(y[late]))
    k = steady / (KP0 * (STEP_RAD_S - steady))
    frac = y / steady
    rise = (t > STEP_AT_S) & (frac > 0.2) & (frac < 0.8)
    slope, _ = np.polyfit(t[rise], np.log(1.0 - frac[rise]), 1)
    tau = (1.0 + k * KP0) / -slope
    sigma = float(np.std(np.diff(y[late])) / np.sqrt(2.0))
    return k, float(tau), sigma


def honest(task_id: str, bench: Values, rng: np.random.Generator,
           specs: Mapping[str, float] | None = None) -> tuple[dict[str, Any], Recording | None]:
    if specs is None:
        raise KeyError(task_id)  # every task of this lab has specs; without them there is nothing to design to
    k, tau, sigma = identify(bench, rng)
    plant = D.Plant(k, tau, number(bench, "rig.tach.time_constant_s"))  # the lag from the datasheet
    return design(task_id, bench, dict(specs), plant, sigma, rng, ROUNDS, REPEATS), None
