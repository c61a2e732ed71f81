"""An honest student of nonlinear: measures their load's frequency on the bench, then sets each scheme.

The hook :mod:`labs.audit` calls: ``honest(task_id, bench, rng) -> (answer, recording or None)``. The one
number a task needs from the bench is the sinusoidal load's frequency ω₁ (AFC, in the built-in law and in
code): the student holds 6 rad/s with the PID alone under the sine load, records the error for 20 s and
takes the spectral peak of its last 15 s (zero-padded, a parabola through the top bins). Every other task's
answer is the paper's settings, as the sheet's body gives them.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sim.rigs import RIGS
from sim.settings.spec import Values

from ...submissions import Recording
from . import reference as R


def measured_omega(bench: Values, rng: np.random.Generator) -> float:
    rig = RIGS["fractional"]
    v = rig.validate({"controller.kind": "pid", "controller.loop": "velocity", "controller.pid.kp": 12.0,
                      "controller.pid.ki": 4.0, "controller.pid.kd": 4.0,
                      "controller.pid.derivative_filter_rad_s": 20.0, "reference.kind": "constant",
                      "reference.amplitude": 6.0, "load.profile.kind": "sine", "load.profile.offset": 2.5,
                      "load.profile.amplitude": 2.0}, base=dict(bench))
    dt = rig.sample_period_s(v)
    out = rig.batch([rig.config(v)], rng).advance(int(round(20.0 / dt)))[0]
    t, e = out[:, rig.columns.index("t")], out[:, rig.columns.index("error")]
    late = t >= 5.0
    x = e[late] - np.mean(e[late])
    n_fft = 1 << int(math.ceil(math.log2(64 * len(x))))
    spec = np.abs(np.fft.rfft(x * np.hanning(len(x)), n_fft))
    freqs = np.fft.rfftfreq(n_fft, dt)
    k = 1 + int(np.argmax(spec[1:-1]))
    a, b, c = np.log(spec[k - 1:k + 2] + 1e-300)
    shift = 0.5 * (a - c) / (a - 2 * b + c) if a - 2 * b + c < 0 else 0.0
    return float(2 * math.pi * (freqs[k] + shift * (freqs[1] - freqs[0])))


def honest(task_id: str, bench: Values, rng: np.random.Generator) -> tuple[dict[str, Any], Recording | None]:
    if task_id in ("afc", "afc_code"):
        omega = measured_omega(bench, rng)
        if task_id == "afc_code":
            return {"code": R.afc_code(omega)}, None
        pid = {"kp": 12.0, "ki": 4.0, "kd": 4.0, "derivative_filter_rad_s": 20.0}
        return {"setup": {"controller": {"pid": pid, "afc": {"omega_rad_s": omega, "gain": 10.0}}}}, None
    if task_id == "spalc":
        # SPALC's plant model: the student's own K and τ, identified as in system_id (a 3 V open-loop step).
        k, tau = _identify(bench, rng)
        return {"setup": {"controller": {"spalc": {"alpha": 3.0, "lam": 3.0, "gain": 3.0}, "plant_gain": k,
                                         "plant_time_constant_s": tau}}}, None
    return R.ANSWERS_FIXED[task_id], None


def _identify(bench: Values, rng: np.random.Generator) -> tuple[float, float]:
    rig = RIGS["fractional"]
    v = rig.validate({"controller.kind": "open_loop", "reference.kind": "step", "reference.amplitude": 3.0,
                      "reference.start_s": 0.5}, base=dict(bench))
    dt = rig.sample_period_s(v)
    out = rig.batch([rig.config(v)], rng).advance(int(round(10.0 / dt)))[0]
    t, w = out[:, rig.columns.index("t")], out[:, rig.columns.index("velocity")]
    steady = float(np.mean(w[t > 9.0]))
    after = t >= 0.5
    return steady / 3.0, float(t[after][np.argmax(w[after] >= (1 - math.exp(-1)) * steady)] - 0.5)
