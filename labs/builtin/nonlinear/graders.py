"""Nonlinear and adaptive control: the criteria of paper 001's experiments, as metrics.

Each is the figure the experiment's summary reports (:mod:`sim.experiments`),
measured on the student's own run — and, for a ratio, on the baseline the
grader runs beside it with the scheme switched off.
"""

from __future__ import annotations

import math

import numpy as np

from sim import metrics as M
from sim.experiments.spalc import cycle_maxima

from ...metrics import Context, metric


def _last_periods(t: np.ndarray, period: float, count: int) -> np.ndarray:
    return t >= t[-1] - count * period


@metric("cancellation_ratio", "run", "", "Cancellation ratio")
def cancellation_ratio(ctx: Context, omega_path: str = "load.profile.omega_rad_s", periods: int = 4) -> float:
    """Error amplitude at the load's frequency with the scheme over without it, in the last whole periods."""
    omega = ctx.num(omega_path)
    period = 2 * math.pi / omega
    tr, base = ctx.run(), ctx.baseline
    assert base is not None
    m = _last_periods(tr["t"], period, periods)
    with_ = M.lockin_amplitude(tr["t"][m], tr["error"][m], omega)
    without = M.lockin_amplitude(base["t"][m], base["error"][m], omega)
    return with_ / without if without > 0 else math.inf


def _period_s(ctx: Context, period_s: float | None) -> float:
    """``period_s`` if given, else the reference's period in force (a spec may have set its frequency)."""
    return period_s if period_s is not None else 2 * math.pi / ctx.num("reference.omega_rad_s")


@metric("error_decay_ratio", "run", "", "Error decay")
def error_decay_ratio(ctx: Context, period_s: float | None = None) -> float:
    """RMS error of the last period over that of the second (repetitive control learns period by period);
    the period is the reference's unless given."""
    period_s = _period_s(ctx, period_s)
    tr = ctx.run()
    t, e = tr["t"], tr["error"]
    second = (t >= period_s) & (t < 2 * period_s)
    return M.rms(e[_last_periods(t, period_s, 1)]) / M.rms(e[second])


@metric("fundamental_decay_ratio", "run", "", "Error decay at the reference's frequency")
def fundamental_decay_ratio(ctx: Context) -> float:
    """The error's amplitude at the reference's frequency ω in the last period over that in the second.

    What repetitive control learns first and best: its loop contracts that component by |1 − T(jω)| a period
    (T the base loop's), small on every motor, while a memory off by δP leaves about ω·δP of it. The error's
    other harmonics carry the encoder's noise the memory accumulates, more on a slower motor: not the
    period's test."""
    omega = ctx.num("reference.omega_rad_s")
    period = 2 * math.pi / omega
    tr = ctx.run()
    t, e = tr["t"], tr["error"]
    second = (t >= period) & (t < 2 * period)
    last = _last_periods(t, period, 1)
    return M.lockin_amplitude(t[last], e[last], omega) / M.lockin_amplitude(t[second], e[second], omega)


@metric("cycle_decay_ratio", "run", "", "Error decay over cycles")
def cycle_decay_ratio(ctx: Context, period_s: float | None = None) -> float:
    """Largest error of the last cycle over that of the first (SPALC's learning over the trajectory); the
    cycle is the reference's period unless given."""
    from sim.trace import Trace

    period_s = _period_s(ctx, period_s)
    tr = ctx.run()
    maxima = cycle_maxima(Trace({"t": tr["t"], "error": tr["error"]}), period_s)
    return float(maxima[-1] / maxima[0])


@metric("friction_estimate_ratio", "run", "", "Friction estimate â / a")
def friction_estimate_ratio(ctx: Context, from_s: float) -> float:
    """Mean â once learnt, over the friction's level a: eq. 11 keeps it between 2a and 3a (+ the viscous part)."""
    tr = ctx.run()
    late = tr["t"] >= from_s
    return float(np.mean(tr["acfc.a_hat"][late])) / ctx.num("load.friction.a")


@metric("chattering_p2p_v", "run", "V", "Chattering")
def chattering_p2p_v(ctx: Context, from_s: float) -> float:
    tr = ctx.run()
    late = tr["t"] >= from_s
    return M.chattering(tr["t"][late], tr["control"][late]).amplitude_p2p


@metric("final_error", "run", "", "Final error")
def final_error(ctx: Context, signal: str = "position", from_s: float = 0.0) -> float:
    """|mean of reference − signal| after ``from_s``."""
    tr = ctx.run()
    late = tr["t"] >= from_s
    return abs(float(np.mean(tr["reference"][late] - tr[signal][late])))


@metric("end_error_mean", "run", "rad", "End-of-step error")
def end_error_mean(ctx: Context, half_period_s: float) -> float:
    """Mean |error| just before each reference switch, in the second half of the run (ACFC's criterion)."""
    from sim.experiments.acfc import end_of_half_period_errors

    errs = end_of_half_period_errors(ctx.run(), half_period_s)
    return float(np.mean(errs[len(errs) // 2:]))


@metric("friction_tracking_error_v", "run", "V", "Friction tracking error")
def friction_tracking_error_v(ctx: Context, from_s: float, moving_rad_s: float = 0.3) -> float:
    """Mean |â sgn ω − f| while the shaft turns faster than ``moving_rad_s`` after ``from_s``: how closely the
    observer follows the friction the brake applies (eq. 11 at the shaft's speed, the rotor's load).

    The observer's error decays at kμ/m̂ as the friction only when its model (m̂ = τ̂/K̂, and 1/K̂ for the
    back-EMF) is the motor's; with another it lags the friction through each acceleration: 0.10–0.13 V on
    the motor's own model, 0.14 V and up with m̂ 3 % low or 10 % high (paper friction, a = 1–1.4 V)."""
    tr = ctx.run()
    w = tr["omega"]
    moving = (tr["t"] >= from_s) & (np.abs(w) > moving_rad_s)
    return float(np.mean(np.abs(tr["acfc.a_hat"][moving] * np.sign(w[moving]) - tr["disturbance"][moving])))
