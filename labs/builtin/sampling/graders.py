"""Sampling and quantisation: closed-form truths for the student's variant, and one found by simulation.

The longest control period is found the way a student would, by running
the lab's PI speed loop at periods from 1 ms up and taking the longest that
still meets the overshoot spec; it is cached per (K, τ), since a class of
students shares few variants' worth of work per grader process.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from sim import metrics as M
from sim.rigs import RIGS

from ...metrics import Context, truth

#: The lab's PI speed loop and its spec (the sheet's body says the same).
PI = {"controller.kind": "pid", "controller.loop": "velocity", "controller.pid.kp": 20.0, "controller.pid.ki": 60.0,
      "controller.pid.kd": 0.0, "reference.kind": "step", "reference.amplitude": 0.4, "reference.start_s": 0.0}
OVERSHOOT_MAX_PCT = 20.0
PERIODS_S = tuple(float(p) for p in np.round(np.geomspace(1e-3, 0.1, 61), 6))
SIGNAL_HZ, ALIAS_SAMPLE_HZ = 900.0, 1000.0


def overshoot_at(values: dict, period_s: float) -> float:
    rig = RIGS["fractional"]
    v = rig.validate({**PI, "rig.sample_period_s": period_s}, base=values)
    n = int(round(3.0 / period_s))
    out = rig.batch([rig.config(v)], np.random.default_rng(0)).advance(n)[0]
    t, w = out[:, rig.columns.index("t")], out[:, rig.columns.index("velocity")]
    return M.step_info(t, w, float(PI["reference.amplitude"])).overshoot_pct if np.all(np.isfinite(w)) else math.inf


@lru_cache(maxsize=256)
def _longest(k: float, tau: float) -> float:
    values = RIGS["fractional"].settings.validate({"rig.motor.gain_rad_s_per_v": k, "rig.motor.time_constant_s": tau,
                                                   "rig.tach.noise_rad_per_s": 0.0})
    best = PERIODS_S[0]
    for p in PERIODS_S:
        if overshoot_at(values, p) > OVERSHOOT_MAX_PCT:
            break
        best = p
    return best


@truth("longest_period")
def longest_period(ctx: Context) -> float:
    return _longest(ctx.num("rig.motor.gain_rad_s_per_v"), ctx.num("rig.motor.time_constant_s"))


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


@truth("alias_frequency")
def alias_frequency(ctx: Context) -> float:
    """Where a 900 Hz sine lands when sampled at 1 kHz: its distance to the nearest multiple of fs."""
    return abs(SIGNAL_HZ - round(SIGNAL_HZ / ALIAS_SAMPLE_HZ) * ALIAS_SAMPLE_HZ)
