"""Sampling and quantisation: closed-form truths for the student's variant, and one found by simulation.

The longest control period is found the way a student would, by running
the lab's PI speed loop at longer and longer periods and taking the longest
that still meets the overshoot spec. What sets it is the plant: the ZOH's
half-period delay eats the phase margin of a loop whose crossover is near
K·Kp/τ, so the answer scales roughly with τ/K — and the sheet varies τ and K
widely enough that two students' answers differ by more than the tolerance.
The search is a bisection over a fine grid (overshoot grows with the period),
cached per variant: a class shares few variants' worth of work per process.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from functools import lru_cache

import numpy as np

from sim import metrics as M
from sim.rigs import RIGS
from sim.settings import Value, number

from ...metrics import Context, truth

#: The lab's PI speed loop and its spec (the sheet's body says the same).
PI: dict[str, Value] = {"controller.kind": "pid", "controller.loop": "velocity", "controller.pid.kp": 20.0,
                        "controller.pid.ki": 60.0, "controller.pid.kd": 0.0, "reference.kind": "step",
                        "reference.amplitude": 0.4, "reference.start_s": 0.0}
OVERSHOOT_MAX_PCT = 20.0
#: Periods tried: 7 % apart, half the answer's 15 % tolerance.
PERIODS_S = tuple(float(p) for p in np.round(np.geomspace(1e-3, 0.3, 86), 6))
#: What the answer depends on: the plant and what the loop reads it with.
PLANT_PATHS = ("rig.motor.gain_rad_s_per_v", "rig.motor.time_constant_s", "rig.daq.bits")
SIGNAL_HZ = 900.0


def overshoot_at(values: Mapping[str, Value], period_s: float) -> float:
    """True overshoot (%) of the lab's PI step at control period ``period_s`` on ``values``; inf if it runs away."""
    rig = RIGS["fractional"]
    v = rig.validate({**PI, "rig.sample_period_s": period_s}, base=dict(values))
    n = int(round(3.0 / period_s))
    out = rig.batch([rig.config(v)], np.random.default_rng(0)).advance(n)[0]
    # The true velocity (the sheet's "the step overshoots"), not the tachometer's codes: at 10 bits one code is
    # ~10 % of the 0.4 rad/s step, and the quantised overshoot was flat and non-monotonic in the period.
    t, w = out[:, rig.columns.index("t")], out[:, rig.columns.index("omega")]
    if not np.all(np.isfinite(w)):
        return math.inf
    return M.step_info(t, w, number(PI, "reference.amplitude")).overshoot_pct


@lru_cache(maxsize=1024)
def _longest(plant: tuple[tuple[str, Value], ...]) -> float:
    values = RIGS["fractional"].settings.validate({**dict(plant), "rig.velocity_window": 4,
                                                   "rig.tach.noise_rad_per_s": 0.0})
    lo, hi = 0, len(PERIODS_S)  # PERIODS_S[lo] meets the spec (at 1 ms it does); PERIODS_S[hi] does not
    if overshoot_at(values, PERIODS_S[-1]) <= OVERSHOOT_MAX_PCT:
        return PERIODS_S[-1]
    hi = len(PERIODS_S) - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if overshoot_at(values, PERIODS_S[mid]) <= OVERSHOOT_MAX_PCT:
            lo = mid
        else:
            hi = mid
    return PERIODS_S[lo]


def longest_period_of(values: Mapping[str, Value]) -> float:
    """The longest period of :data:`PERIODS_S` at which the PI step overshoots by at most 20 %."""
    return _longest(tuple((p, values[p]) for p in PLANT_PATHS))


@truth("longest_period")
def longest_period(ctx: Context) -> float:
    return longest_period_of(ctx.setup)


@truth("encoder_velocity_resolution")
def encoder_velocity_resolution(ctx: Context) -> float:
    """One count over the difference window: 2π / (lines · quadrature · window · period) rad/s."""
    counts = ctx.num("rig.encoder.lines") * ctx.num("rig.encoder.quadrature")
    return 2 * math.pi / (counts * ctx.num("rig.velocity_window") * ctx.num("rig.sample_period_s"))


@truth("loadcell_torque_lsb")
def loadcell_torque_lsb(ctx: Context) -> float:
    """One ADC code of the load-cell channel, as torque: 2·range/2^bits volts, over V/N, times the arm."""
    lsb_v = 2 * ctx.num("rig.daq.loadcell_range_v") / 2 ** ctx.num("rig.daq.bits")
    return lsb_v / ctx.num("rig.loadcell.conditioner_v_per_n") * ctx.num("rig.loadcell.arm_m")


def alias_of(signal_hz: float, sample_hz: float) -> float:
    """Where a sine of ``signal_hz`` lands when sampled at ``sample_hz``: its distance to the nearest multiple."""
    return abs(signal_hz - round(signal_hz / sample_hz) * sample_hz)


@truth("alias_frequency")
def alias_frequency(ctx: Context) -> float:
    """Where the 900 Hz ripple lands at the student's own sampling rate (1 / their control period)."""
    return alias_of(SIGNAL_HZ, 1.0 / ctx.num("rig.sample_period_s"))
