"""An honest student of sampling: works each task as the sheet's text says, from what their bench shows.

The hook :mod:`labs.audit` calls (see ``labs/builtin/system_id/honest.py`` for its contract)::

    honest(task_id, bench, rng) -> (answer, recording or None)

Task 1 is measured: the lab's PI step is run on the bench, with its tachometer noise and ADC, at longer
and longer control periods — doubling until the overshoot is past the spec, bisecting to a 4 % bracket,
then sweeping nine periods across it and interpolating the 20 % crossing with a straight line. Each
period's step is repeated and the recorded velocities averaged, and the tachometer's 7 ms lag (the bench
shows it) is taken out where the period is longer than it, as a student reads the overshoot off a plot of
their own samples.
Task 2 is measured too: the sheet's 900 Hz sine on the brake's load, a second of the load cell's force
recorded at the bench's own control period, and the ripple's frequency read off its spectrum.
Tasks 3–4 are worked with the textbook formulas the sheet points to (one encoder count over the difference
window, one ADC code through the conditioner and the arm) from the bench's settings, which a recording
gives (tests/app/labs/test_honest_students.py reads them off one).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sim.rigs import RIGS
from sim.settings import Values, number, whole

from ...submissions import Recording

KP, KI, STEP_RAD_S = 20.0, 10.0, 0.4
#: The step 0.2 s into the run, as the bench's reference starts it: the loop at rest first.
STEP_AT_S = 0.2
RUN_S = 2.0
OVERSHOOT_MAX_PCT = 20.0
FIRST_PERIOD_S, LAST_PERIOD_S = 1e-3, 0.5
#: Repeats of each step: the tachometer's 0.01 rad/s noise is 2.5 % of the 0.4 rad/s step, and it enters
#: twice — in the sample the loop acts on at the step (its kick is Kp times it) and in the sample read at
#: the peak — about 4 points of overshoot a run, 3 % of period. Four runs while searching; 24 at each of the
#: sweep's nine periods bring the crossing to 0.24 % rms (12: 0.37 %), within the sheet's 1.5 % at 6 σ.
SEARCH_RUNS, SWEEP_RUNS = 4, 24
#: Task 2's ripple: a 900 Hz sine of 20 V (motor-volt equivalent, 0.5 N·m) on the brake's load. The housing
#: (100 Hz) passes little of a 700 Hz alias — at worst 0.15 of a code of a 10-bit force channel — but the cell's
#: noise (0.2 code) dithers it and a second's spectrum (1,000-1,700 samples) lifts it clear: at most 0.05 Hz off
#: over 150 benches. At 5 V one bench in 40 read the noise's peak instead.
RIPPLE_HZ, RIPPLE_V, RIPPLE_RECORD_S = 900.0, 20.0, 1.0
#: The bisection stops at a 4 % bracket; the sweep spans it and 4 % either side, in nine periods.
BRACKET, SWEEP_MARGIN, SWEEP_POINTS = 1.04, 1.04, 9


def bench_overshoot(bench: Values, period_s: float, rng: np.random.Generator, runs: int,
                    undo_lag: bool = True) -> float:
    """Overshoot (%) of the lab's PI step at ``period_s``, from the mean of ``runs`` recorded steps on the bench,
    noise and all, with the tachometer's first-order lag undone (``undo_lag``); inf if it runs away."""
    rig = RIGS["fractional"]
    v = rig.validate({"rig.sample_period_s": period_s, "controller.kind": "pid", "controller.loop": "velocity",
                      "controller.pid.kp": KP, "controller.pid.ki": KI, "controller.pid.kd": 0.0,
                      "reference.kind": "step", "reference.amplitude": STEP_RAD_S,
                      "reference.start_s": STEP_AT_S}, base=dict(bench))
    config = rig.config(v)
    out = rig.batch([config] * runs, rng).advance(int(round((STEP_AT_S + RUN_S) / period_s)))
    t = out[0, :, rig.columns.index("t")]
    w = out[:, :, rig.columns.index("velocity")].mean(axis=0)
    if not np.all(np.isfinite(w)):
        return math.inf
    lag_s = number(bench, "rig.tach.time_constant_s")
    if undo_lag and period_s >= lag_s:
        # The tachometer reads a first-order lag of the shaft's speed, v[k] = a·v[k−1] + (1 − a)·ω[k] with
        # a = e^(−T/τt): undone, since at 20 ms (a = 0.06) it takes 7 points off a 20 % overshoot. At periods
        # shorter than the lag, undoing it would multiply the noise by (1 + a)/(1 − a); the overshoot there is far
        # under the spec, and the lag only lowers it further.
        a = math.exp(-period_s / lag_s)
        t, w = t[1:], (w[1:] - a * w[:-1]) / (1.0 - a)
    after = t >= STEP_AT_S
    return max(0.0, (float(np.max(w[after])) / STEP_RAD_S - 1.0) * 100.0)


def _meets(bench: Values, period_s: float, rng: np.random.Generator) -> bool:
    return bench_overshoot(bench, period_s, rng, SEARCH_RUNS) <= OVERSHOOT_MAX_PCT


def longest_period(bench: Values, rng: np.random.Generator) -> float:
    """Double the period from 1 ms until the step overshoots past the spec, bisect to a 4 % bracket, then sweep
    across it and interpolate where the overshoot crosses 20 %."""
    good, bad = FIRST_PERIOD_S, 2 * FIRST_PERIOD_S
    while _meets(bench, bad, rng):
        if bad >= LAST_PERIOD_S:
            return LAST_PERIOD_S
        good, bad = bad, min(2 * bad, LAST_PERIOD_S)
    while bad / good > BRACKET:
        mid = math.sqrt(good * bad)
        good, bad = (mid, bad) if _meets(bench, mid, rng) else (good, mid)
    periods = np.geomspace(good / SWEEP_MARGIN, min(bad * SWEEP_MARGIN, LAST_PERIOD_S), SWEEP_POINTS)
    overshoot = np.array([bench_overshoot(bench, float(p), rng, SWEEP_RUNS) for p in periods])
    near = np.isfinite(overshoot) & (np.abs(overshoot - OVERSHOOT_MAX_PCT) < 15.0)
    if near.sum() >= 3:
        slope, offset = np.polyfit(np.log(periods[near]), overshoot[near], 1)
        if slope > 0:
            return float(math.exp((OVERSHOOT_MAX_PCT - offset) / slope))
    return math.sqrt(good * bad)


def apparent_ripple_hz(bench: Values, rng: np.random.Generator) -> float:
    """Put the sheet's 900 Hz sine on the brake's load, record a second of the load cell's force at the bench's own
    control period, and read the ripple's frequency off its spectrum: the peak of a Hann-windowed FFT (16× zero
    padded), refined by a parabola through the log magnitudes of the peak and its neighbours."""
    rig = RIGS["fractional"]
    v = rig.validate({"controller.kind": "open_loop", "reference.kind": "constant", "reference.amplitude": 0.0,
                      "load.profile.kind": "sine", "load.profile.offset": 0.0,
                      "load.profile.amplitude": RIPPLE_V, "load.profile.omega_rad_s": 2 * math.pi * RIPPLE_HZ},
                     base=dict(bench))
    period_s = number(v, "rig.sample_period_s")
    out = rig.batch([rig.config(v)], rng).advance(int(round(RIPPLE_RECORD_S / period_s)))[0]
    force = out[:, rig.columns.index("loadcell_force")]
    x = (force - force.mean()) * np.hanning(len(force))
    n = 16 * len(x)
    spectrum = np.abs(np.fft.rfft(x, n))
    k = int(np.argmax(spectrum[1:-1])) + 1
    a, b, c = np.log(spectrum[k - 1:k + 2])
    return float((k + 0.5 * (a - c) / (a - 2 * b + c)) / (n * period_s))


def honest(task_id: str, bench: Values, rng: np.random.Generator) -> tuple[dict[str, Any], Recording | None]:
    if task_id == "longest_period":
        return {"period_s": longest_period(bench, rng)}, None
    if task_id == "alias":
        return {"alias_hz": apparent_ripple_hz(bench, rng)}, None
    if task_id == "encoder_velocity":
        counts = whole(bench, "rig.encoder.lines") * whole(bench, "rig.encoder.quadrature")
        window = whole(bench, "rig.velocity_window")
        return {"resolution_rad_s": 2 * math.pi / (counts * window * number(bench, "rig.sample_period_s"))}, None
    if task_id == "adc_bits":
        lsb_v = 2 * number(bench, "rig.daq.loadcell_range_v") / 2 ** whole(bench, "rig.daq.bits")
        return {"lsb_nm": lsb_v / number(bench, "rig.loadcell.conditioner_v_per_n")
                * number(bench, "rig.loadcell.arm_m")}, None
    raise KeyError(task_id)
