"""Adaptive Coulomb friction compensation (Friedland & Park), paper 001 §IV-C.

The brake emulates ``f(v) = a(2 + e^(−b|v|) + c|v|) sgn v`` (a = 1.2, b = 1,
c = 0.1) from the measured velocity; a PD position loop (Kp 5, Kd 0.5)
follows a 0.05 Hz square wave 0 ↔ 2 rad; ACFC adds ``â sgn v``.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..controllers import ACFCParams, ControllerSpec, PIDParams
from ..rigs.fractional.batch import SessionConfig
from ..rigs.fractional.experiment_keys import build_rig, rig_parameters, run_variants
from ..rigs.fractional.loads import Friction, LoadSpec
from ..trace import Trace
from ..waveforms import Waveform
from .base import Experiment, Value, common, key

PARAMETERS = common(80.0) + (
    key("friction.a", 1.2, "V", "friction level a (motor-volt equivalent)", minimum=0.0),
    key("friction.b", 1.0, "s/rad", "Stribeck decay b", minimum=0.0),
    key("friction.c", 0.1, "s/rad", "viscous part c", minimum=0.0),
    key("square.period", 20.0, "s", "period of the square-wave position reference", minimum=0.01),
    key("square.amplitude", 2.0, "rad", "high level of the square wave (low level 0)"),
    key("pd.kp", 5.0, "V/rad", "proportional gain"),
    key("pd.kd", 0.5, "V·s/rad", "derivative gain (filtered, on the measurement)"),
    key("pd.filter", 100.0, "rad/s", "derivative filter N", minimum=1e-3),
    key("acfc.k", 10.0, "V·s/rad", "observer gain k", minimum=1e-6),
    key("acfc.mu", 1.0, "", "observer exponent μ", minimum=1.0),
) + rig_parameters()


def _simulate(p: Mapping[str, Value]) -> dict[str, Trace]:
    pd = PIDParams(kp=float(p["pd.kp"]), ki=0.0, kd=float(p["pd.kd"]), derivative_filter_rad_s=float(p["pd.filter"]))
    reference = Waveform.square(0.0, float(p["square.amplitude"]), float(p["square.period"]))
    load = LoadSpec(friction=Friction("paper", float(p["friction.a"]), float(p["friction.b"]), float(p["friction.c"])))
    rig = build_rig(p)
    gain, tau = float(p["rig.motor.gain_rad_s_per_v"]), float(p["rig.motor.time_constant_s"])
    configs = {
        variant: SessionConfig(rig=rig, reference=reference, load=load,
                               controller=ControllerSpec(kind=kind, loop="position", pid=pd, plant_gain=gain,
                                                         plant_time_constant_s=tau,
                                                         acfc=ACFCParams(float(p["acfc.k"]), float(p["acfc.mu"]))))
        for variant, kind in (("baseline", "pid"), ("acfc", "acfc"))
    }
    traces = run_variants(configs, p)
    return {v: tr.with_columns({"a_hat": tr["acfc.a_hat"] if v == "acfc" else np.zeros(len(tr))}, {"a_hat": "V"})
            for v, tr in traces.items()}


def end_of_half_period_errors(tr: Trace, half_period_s: float) -> np.ndarray:
    """|error| in the last sample before each reference switch."""
    t = tr["t"]
    dt = t[1] - t[0]
    # The sample at t[-1] is the last before a switch at t[-1] + dt.
    ends = np.arange(half_period_s, t[-1] + 1.5 * dt, half_period_s)
    idx = np.clip(np.searchsorted(t, ends - dt / 2) - 1, 0, len(t) - 1)
    return np.abs(tr["error"][idx])


def _summarise(traces: dict[str, Trace], p: Mapping[str, Value]) -> dict[str, dict[str, float]]:
    half = float(p["square.period"]) / 2
    out = {}
    for variant, tr in traces.items():
        errs = end_of_half_period_errors(tr, half)
        if len(errs) == 0:
            errs = np.array([np.nan])
        tail = errs[len(errs) // 2:]
        out[variant] = {
            "end_error_mean_rad": float(np.mean(tail)),
            "end_error_max_rad": float(np.max(tail)),
            "a_hat_final_V": float(tr["a_hat"][-1]),
        }
    return out


EXPERIMENT = Experiment(
    name="acfc",
    title="Adaptive Coulomb friction compensation",
    variants=("baseline", "acfc"),
    parameters=PARAMETERS,
    simulate=_simulate,
    summarise=_summarise,
    columns=("t", "reference", "position", "velocity", "control", "error", "a_hat", "disturbance", "theta"),
    figure=(("position", "position [rad]"), ("error", "error [rad]"), ("a_hat", "â [V]"),
            ("control", "control [V]")),
    units=(("reference", "rad"), ("error", "rad")),
)
