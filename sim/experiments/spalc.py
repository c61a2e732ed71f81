"""State-periodic adaptive learning control (Ahn, Chen & Moore), paper 001 §IV-D.

The brake emulates a load periodic in *position*, ``a(x) sgn v`` with
``a(x) = 3 + 1.5 sin x`` rad/s² (in volts through the controller's nominal
model, ``τ/K``); ``x_d = 2π sin(2πt/20)`` travels s_p = 8π rad a cycle.
The controller linearises the motor with its nominal model, so the plant it
sees is the paper's ``v' = −a(x) sgn v + u``. ``pd`` is the same law with
learning off (â ≡ 0).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ..controllers import ControllerSpec, SPALCParams
from ..rigs.fractional.batch import SessionConfig
from ..rigs.fractional.experiment_keys import build_rig, rig_parameters, run_variants
from ..rigs.fractional.loads import LoadSpec, StatePeriodic
from ..trace import Trace
from ..waveforms import Waveform
from .base import Experiment, Value, common, key

PARAMETERS = common(200.0) + (
    key("load.offset", 3.0, "rad/s²", "constant part of a(x)"),
    key("load.amplitude", 1.5, "rad/s²", "amplitude of the position-periodic part of a(x)"),
    key("load.frequency", 1.0, "1/rad", "spatial frequency of a(x) = offset + amplitude·sin(frequency·x)"),
    key("reference.amplitude", 2 * math.pi, "rad", "amplitude of x_d"),
    key("reference.period", 20.0, "s", "period of x_d", minimum=0.1),
    key("spalc.alpha", 3.0, "1/s", "error-dynamics pole α", minimum=1e-6),
    key("spalc.lambda", 3.0, "1/s", "error-dynamics pole λ", minimum=1e-6),
    key("spalc.gain", 3.0, "1/s", "learning gain K", minimum=0.0),
) + rig_parameters()


def trajectory_period_rad(p: Mapping[str, Value]) -> float:
    """Distance x_d travels in one period: four times its amplitude."""
    return 4.0 * abs(float(p["reference.amplitude"]))


def _simulate(p: Mapping[str, Value]) -> dict[str, Trace]:
    m = float(p["rig.motor.time_constant_s"]) / float(p["rig.motor.gain_rad_s_per_v"])
    load = LoadSpec(state_periodic=StatePeriodic(offset=m * float(p["load.offset"]),
                                                 amplitude=m * float(p["load.amplitude"]),
                                                 frequency_per_rad=float(p["load.frequency"])))
    reference = Waveform.sine(float(p["reference.amplitude"]), 2 * math.pi / float(p["reference.period"]))
    rig = build_rig(p)
    configs = {}
    for variant, gain in (("pd", 0.0), ("spalc", float(p["spalc.gain"]))):
        spalc = SPALCParams(alpha=float(p["spalc.alpha"]), lam=float(p["spalc.lambda"]), gain=gain,
                            trajectory_period_rad=trajectory_period_rad(p))
        configs[variant] = SessionConfig(
            rig=rig, reference=reference, load=load,
            controller=ControllerSpec(kind="spalc", loop="position", spalc=spalc,
                                      plant_gain=float(p["rig.motor.gain_rad_s_per_v"]),
                                      plant_time_constant_s=float(p["rig.motor.time_constant_s"])))
    traces = run_variants(configs, p)
    return {v: tr.with_columns({"a_hat": tr["spalc.a_hat"], "distance": tr["spalc.distance"]},
                               {"a_hat": "rad/s²", "distance": "rad"})
            for v, tr in traces.items()}


def cycle_maxima(tr: Trace, period_s: float) -> np.ndarray:
    """max |error| in each whole reference period."""
    t = tr["t"]
    dt = t[1] - t[0]
    n = int(np.floor((t[-1] - t[0] + 1.5 * dt) / period_s))
    cycle = ((t - t[0]) // period_s).astype(int)
    e = np.abs(tr["error"])
    return np.array([e[cycle == k].max() for k in range(n)])


def _summarise(traces: dict[str, Trace], p: Mapping[str, Value]) -> dict[str, dict[str, float]]:
    period = float(p["reference.period"])
    out = {}
    for variant, tr in traces.items():
        maxima = cycle_maxima(tr, period)
        if len(maxima) == 0:
            maxima = np.array([np.nan])
        out[variant] = {
            "first_cycle_max_error_rad": float(maxima[0]),
            "second_cycle_max_error_rad": float(maxima[1]) if len(maxima) > 1 else float("nan"),
            "last_cycle_max_error_rad": float(maxima[-1]),
            "cycles": float(len(maxima)),
        }
    return out


EXPERIMENT = Experiment(
    name="spalc",
    title="State-periodic adaptive learning control of a position-periodic load",
    variants=("pd", "spalc"),
    parameters=PARAMETERS,
    simulate=_simulate,
    summarise=_summarise,
    columns=("t", "reference", "position", "velocity", "control", "error", "a_hat", "disturbance", "distance"),
    figure=(("position", "position [rad]"), ("error", "error [rad]"), ("a_hat", "â [rad/s²]"),
            ("control", "control [V]")),
    units=(("reference", "rad"), ("error", "rad")),
)
