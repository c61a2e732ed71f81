"""An honest student of nonlinear: measures what is their own on the bench, reads their task's spec, then
sets each scheme at the paper's gains.

The hook :mod:`labs.audit` calls: ``honest(task_id, bench, rng, specs=...) -> (answer, recording or None)``.

- AFC (the built-in law and in code): the load's frequency ω₁. The student holds 6 rad/s with the PID alone
  under the sine load, records the error for 20 s and takes the spectral peak of its last 15 s (zero-padded,
  a parabola through the top bins).
- RC: the memory from their reference's frequency (their spec), one period less the filter's lag.
- SPALC: s_p = 4A from their amplitude (their spec); the plant model K, τ from a 3 V open-loop step.
- ACFC: the plant model from the same step.
- SMC: the pendulum's weight, as the volts a PID needs to hold it at 90° (the mean of the last 4 s of 10).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from sim.rigs import RIGS
from sim.settings import Values

from ...submissions import Recording
from . import reference as R


def measured_omega(bench: Values, rng: np.random.Generator) -> float:
    run = _run({"controller.kind": "pid", "controller.loop": "velocity", "controller.pid.kp": 12.0,
                "controller.pid.ki": 4.0, "controller.pid.kd": 4.0, "controller.pid.derivative_filter_rad_s": 20.0,
                "reference.kind": "constant", "reference.amplitude": 6.0, "load.profile.kind": "sine",
                "load.profile.offset": 2.5, "load.profile.amplitude": 2.0, "load.pendulum.gain_v": 0.0},
               bench, rng, 20.0)
    t, e = run["t"], run["error"]
    dt = float(t[1] - t[0])
    late = t >= 5.0
    x = e[late] - np.mean(e[late])
    n_fft = 1 << int(math.ceil(math.log2(64 * len(x))))
    spec = np.abs(np.fft.rfft(x * np.hanning(len(x)), n_fft))
    freqs = np.fft.rfftfreq(n_fft, dt)
    k = 1 + int(np.argmax(spec[1:-1]))
    a, b, c = np.log(spec[k - 1:k + 2] + 1e-300)
    shift = 0.5 * (a - c) / (a - 2 * b + c) if a - 2 * b + c < 0 else 0.0
    return float(2 * math.pi * (freqs[k] + shift * (freqs[1] - freqs[0])))


def honest(task_id: str, bench: Values, rng: np.random.Generator,
           specs: Mapping[str, float] | None = None) -> tuple[dict[str, Any], Recording | None]:
    if task_id in ("afc", "afc_code"):
        omega = measured_omega(bench, rng)
        return ({"code": R.afc_code(omega)} if task_id == "afc_code" else R.afc(omega)), None
    if task_id == "rc":
        assert specs is not None
        return R.rc(specs["omega"]), None
    if task_id == "spalc":
        assert specs is not None
        return R.spalc(specs["amplitude"], *_identify(bench, rng)), None
    if task_id == "acfc":
        return R.acfc(*_identify(bench, rng)), None
    if task_id == "smc":
        return R.smc(measured_pendulum_gain(bench, rng)), None
    raise KeyError(task_id)


def _run(changes: dict[str, Any], bench: Values, rng: np.random.Generator, duration_s: float) -> dict[str, np.ndarray]:
    """One bench-like run (the bench's noise and quantisation): its columns by name."""
    rig = RIGS["fractional"]
    v = rig.validate(changes, base=dict(bench))
    out = rig.batch([rig.config(v)], rng).advance(int(round(duration_s / rig.sample_period_s(v))))[0]
    return {name: out[:, i] for i, name in enumerate(rig.columns)}


def measured_pendulum_gain(bench: Values, rng: np.random.Generator) -> float:
    """The volts that hold the pendulum at 90° (where its gravity is all of its weight): a PID on the angle,
    its integral taking up the load, averaged once settled."""
    run = _run({"controller.kind": "pid", "controller.loop": "position", "controller.pid.kp": 10.0,
                "controller.pid.ki": 5.0, "controller.pid.kd": 1.0, "controller.pid.derivative_filter_rad_s": 20.0,
                "reference.kind": "constant", "reference.amplitude": math.pi / 2, "load.profile.kind": "constant",
                "load.profile.offset": 0.0}, bench, rng, 10.0)
    return float(np.mean(run["control"][run["t"] >= 6.0]))


def _identify(bench: Values, rng: np.random.Generator) -> tuple[float, float]:
    """K and τ from a 3 V open-loop step (as in system_id): the steady speed over 3 V, and the time to 63 %."""
    run = _run({"controller.kind": "open_loop", "reference.kind": "step", "reference.amplitude": 3.0,
                "reference.start_s": 0.5, "load.pendulum.gain_v": 0.0}, bench, rng, 10.0)
    t, w = run["t"], run["velocity"]
    steady = float(np.mean(w[t > 9.0]))
    after = t >= 0.5
    return steady / 3.0, float(t[after][np.argmax(w[after] >= (1 - math.exp(-1)) * steady)] - 0.5)
