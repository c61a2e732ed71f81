"""Sampling and quantisation: closed-form truths for the student's variant, and one found by simulation.

The longest control period is the longest at which the lab's PI speed step overshoots by at most 20 %, on
the true shaft speed (no tachometer noise; the loop reads its tachometer through the DAQ as the bench
does). What sets it is the zero-order hold: the step's first period drives the motor with Kp·0.4 V held
for the whole period (the integral joins from the next), so the first sample lands at
K·Kp·0.4·(1 − e^(−(T − L/R)/τ)), the armature's L/R = 1 ms delaying the torque — 20 % over the step at
T ≈ 1.2·τ/(K·Kp) + 1 ms (tests/labs/builtin/test_sampling.py holds the truth to it within 0.3 %). The
answer scales with τ/K, which the sheet draws from 0.32 to 7.3 (T from 20 ms to 0.46 s), and the overshoot
there climbs 1.2 points per 1 % of period, so a bench sweep resolves it. The search doubles from 1 ms,
then bisects geometrically to 0.05 %, cached per variant.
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
                        "controller.pid.ki": 10.0, "controller.pid.kd": 0.0, "reference.kind": "step",
                        "reference.amplitude": 0.4, "reference.start_s": 0.0}
OVERSHOOT_MAX_PCT = 20.0
#: The shortest period tried, and the longest the rig accepts.
FIRST_PERIOD_S, LAST_PERIOD_S = 1e-3, 0.5
#: Bisect until the bracket is 0.05 % wide: a fortieth of the answer's tolerance.
BRACKET = 1.0005
RUN_S = 3.0
#: What the answer depends on: the plant and what the loop reads it with.
PLANT_PATHS = ("rig.motor.gain_rad_s_per_v", "rig.motor.time_constant_s", "rig.daq.bits",
               "rig.daq.tach_range_v")
SIGNAL_HZ = 900.0


def overshoot_at(values: Mapping[str, Value], period_s: float) -> float:
    """True overshoot (%) of the lab's PI step at control period ``period_s`` on ``values``; inf if it runs away."""
    rig = RIGS["fractional"]
    v = rig.validate({**PI, "rig.sample_period_s": period_s}, base=dict(values))
    n = max(int(round(RUN_S / period_s)), 2)
    out = rig.batch([rig.config(v)], np.random.default_rng(0)).advance(n)[0]
    # The true velocity (the sheet's "the step overshoots"), not the tachometer's codes. Between samples the
    # motor relaxes exponentially towards the held volts, so the sampled peak is the continuous one.
    t, w = out[:, rig.columns.index("t")], out[:, rig.columns.index("omega")]
    if not np.all(np.isfinite(w)):
        return math.inf
    return M.step_info(t, w, number(PI, "reference.amplitude")).overshoot_pct


@lru_cache(maxsize=1024)
def _longest(plant: tuple[tuple[str, Value], ...]) -> float:
    values = RIGS["fractional"].settings.validate({**dict(plant), "rig.velocity_window": 4,
                                                   "rig.tach.noise_rad_per_s": 0.0})
    good, bad = FIRST_PERIOD_S, 2 * FIRST_PERIOD_S
    if overshoot_at(values, good) > OVERSHOOT_MAX_PCT:
        return 0.0  # no period meets the spec; the sheet's ranges never draw such a motor (a test holds them)
    while overshoot_at(values, bad) <= OVERSHOOT_MAX_PCT:
        if bad >= LAST_PERIOD_S:
            return LAST_PERIOD_S
        good, bad = bad, min(2 * bad, LAST_PERIOD_S)
    while bad / good > BRACKET:
        mid = math.sqrt(good * bad)
        if overshoot_at(values, mid) <= OVERSHOOT_MAX_PCT:
            good = mid
        else:
            bad = mid
    return good


def longest_period_of(values: Mapping[str, Value]) -> float:
    """The longest control period (s) at which the lab's PI step overshoots by at most 20 %."""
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
