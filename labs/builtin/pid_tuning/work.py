"""Working a pid_tuning task: design on the model (:mod:`.design`), try it on the bench, correct, submit.

A run "on the bench" is the task's visible scenario on the student's own bench (their variant, the task's
base settings and the specs that set a setting), with the rig's noise and quantisation: what the student's
live session shows them. ``repeats`` runs of it are averaged (a careful student repeats a noisy
measurement; the reference repeats it more). The honest student (:mod:`.honest`) works from the K and τ
they identified, the reference (:mod:`.reference`) from the true ones.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy.signal import lfilter

import labs
from labs import metrics as MX
from sim.rigs import RIGS
from sim.settings import Value, Values
from sim.trace import Trace

from . import design as D

#: Within these of the spec (points of overshoot, relative rise time) the bench's try is kept: a fifth of
#: the overshoot's ±1 point, a fifth of the rise time's ±5 %.
CLOSE = (0.2, 0.01)
#: The least damping ratio of a load-rejecting PI, and when the sheet's brake steps.
ZETA_LOAD, LOAD_AT_S = 0.7, 3.0


def bench_runs(task_id: str, bench: Values, specs: Mapping[str, float], setup: Mapping[str, Any],
               rng: np.random.Generator, repeats: int = 1) -> list[Trace]:
    """``repeats`` runs of the task's visible scenario on the bench with ``setup`` (a setup answer,
    ``{"setup": {...}}``)."""
    sheet = labs.builtin_sheet("pid_tuning")
    task = sheet.task(task_id)
    assert task.run is not None
    rig = RIGS[sheet.rig]
    visible = next(s for s in task.run.scenarios if not s.hidden)
    changes: dict[str, Value] = {**dict(task.run.base), **task.spec_settings(specs), **dict(visible.changes),
                                 **_flat(setup["setup"])}
    row = rig.validate(changes, base=dict(bench))
    out = rig.batch([rig.config(row)] * repeats, rng).advance(int(round(task.run.duration_s /
                                                                        rig.sample_period_s(row))))
    return [Trace.from_array(rig.columns, o) for o in out]


def _flat(setup: Mapping[str, Any], prefix: str = "") -> dict[str, Value]:
    out: dict[str, Value] = {}
    for k, v in setup.items():
        if isinstance(v, Mapping):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _measure(traces: list[Trace], metric: str, **args: Any) -> float:
    return float(np.mean([MX.METRICS[metric].fn(MX.Context({}, tr), **args) for tr in traces]))


def tune_step(task_id: str, bench: Values, specs: Mapping[str, float], plant: D.Plant, rng: np.random.Generator,
              rounds: int, repeats: int, kd: float = 0.0, n: float = 100.0,
              close: tuple[float, float] = CLOSE) -> D.Gains:
    """Gains for the step's overshoot and rise time: solved on the model, tried on the bench and the model's
    targets moved by what the bench missed, up to ``rounds`` times."""
    signal = "position" if plant.position else "velocity"
    spec = (specs["overshoot"], specs["rise"])
    aim = spec
    g = D.solve_gains(plant, *aim, _with_n(D.textbook(plant, *aim, kd=kd), n))
    for _ in range(rounds):
        traces = bench_runs(task_id, bench, specs, g.setup(), rng, repeats)
        measured = (_measure(traces, "overshoot_pct", signal=signal, start_s=0.2),
                    _measure(traces, "rise_time_s", signal=signal, start_s=0.2))
        if abs(measured[0] - spec[0]) < close[0] and abs(math.log(measured[1] / spec[1])) < close[1]:
            break
        aim = D.corrected_targets(spec, aim, measured)
        g = D.solve_gains(plant, *aim, g)
    return g


def _with_n(g: D.Gains, n: float) -> D.Gains:
    return D.Gains(g.kp, g.ki, g.kd, n)


def noise_of(g: D.Gains, sigma: float, samples: int = 4000, seed: int = 0) -> float:
    """RMS of the control's sample-to-sample change that tachometer noise of σ (white, per sample) causes
    through the PID: ``u = −Kp·n + D``, ``D[k] = (D[k−1] − Kd·N·(n[k] − n[k−1]))/(1 + N·dt)`` (the rig's
    law). The integral's share is a thousandth of it and left out."""
    x = np.random.default_rng(seed).normal(0.0, sigma, samples)
    a = 1.0 / (1.0 + g.n * D.DT_S)
    d = lfilter([-a * g.kd * g.n], [1.0, -a], np.diff(x, prepend=x[0]))
    u = -g.kp * x + d
    return float(np.sqrt(np.mean(np.diff(u) ** 2)))


def corner_for_noise(g: D.Gains, sigma: float, budget: float, lowest: float) -> float:
    """The highest derivative corner N (at least ``lowest``) whose noise stays within ``budget``: bisection."""
    lo, hi = math.log(lowest), math.log(1000.0)
    if noise_of(_with_n(g, lowest), sigma) > budget:
        return lowest
    for _ in range(25):
        mid = (lo + hi) / 2.0
        if noise_of(_with_n(g, math.exp(mid)), sigma) > budget:
            hi = mid
        else:
            lo = mid
    return math.exp(lo)


def tune_filter(bench: Values, specs: Mapping[str, float], plant: D.Plant, sigma: float, rng: np.random.Generator,
                rounds: int, repeats: int, lowest: float) -> D.Gains:
    """derivative_filter: Kd is the spec's; the corner as high as three quarters of the noise budget allows
    (the rest for what the model of the noise leaves out), the PI solved on the model with that derivative
    and tried on the bench as a step is; the corner lowered once if the bench's noise came near the budget."""
    kd, os_, rise = specs["kd"], specs["overshoot"], specs["rise"]
    budget = 0.75 * specs["noise"]
    g = _with_n(D.textbook(plant, os_, rise, kd=kd), 100.0)
    for _ in range(2):  # the corner depends on Kp, Kp on the corner: twice round is enough
        g = D.solve_gains(plant, os_, rise, _with_n(g, corner_for_noise(g, sigma, budget, lowest)))
    g = tune_step("derivative_filter", bench, specs, plant, rng, rounds, repeats, kd=kd, n=g.n)
    noise = _measure(bench_runs("derivative_filter", bench, specs, g.setup(), rng, repeats),
                     "control_noise_rms_v", from_s=2.0)
    if noise > 0.85 * specs["noise"]:
        n = corner_for_noise(g, sigma, budget * 0.75 * specs["noise"] / noise, lowest)
        g = tune_step("derivative_filter", bench, specs, plant, rng, rounds, repeats, kd=kd, n=n)
    return g


def tune_load(bench: Values, specs: Mapping[str, float], plant: D.Plant, rng: np.random.Generator, rounds: int,
              repeats: int) -> D.Gains:
    """load_step: Ki = load/angle (the integrator makes up the load), Kp for four fifths of the dip on the
    model and a damping ratio of at least 0.7 (``s² + (1 + K·Kp)/τ·s + K·Ki/τ``: a loop that rings would
    still be settling when the brake steps); on the bench, Ki scaled by the angle it lost and Kp raised if
    the dip came near the spec."""
    load, lost, dip = specs["load"], specs["lost"], specs["dip"]
    ki = load / lost
    damped = (2.0 * ZETA_LOAD * math.sqrt(plant.gain * ki * plant.tau_s) - 1.0) / plant.gain
    kp = max(D.kp_for_dip(plant, ki, 0.8 * dip, load), damped)
    for _ in range(rounds):
        traces = bench_runs("load_step", bench, specs, D.Gains(kp, ki).setup(), rng, repeats)
        lost_b = _measure(traces, "integrated_error", signal="velocity", start_s=LOAD_AT_S)
        dip_b = _measure(traces, "max_dip", signal="velocity", start_s=LOAD_AT_S)
        if abs(lost_b / lost - 1.0) < 0.01 and dip_b < 0.9 * dip:
            break
        ki *= lost_b / lost
        if dip_b >= 0.9 * dip:
            kp *= dip_b / (0.8 * dip)
    return D.Gains(kp, ki)
