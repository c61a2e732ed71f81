"""Sliding-mode control of an emulated pendulum (Khalil's example), paper 001 §IV-E.

The brake emulates gravity ``d = g·sin θ`` volts, so with the motor's own
damping and gain the rig *is* the pendulum
``x₂' = −(g₀/l) sin(x₁+δ₁) − (k₀/m) x₂ + u/(ml²)`` with g₀/l = g·K/τ,
k₀/m = 1/τ, 1/(ml²) = K/τ. The target is θ = π/2 (δ₁). Chattering needs
unmodelled dynamics: a 5 ms amplifier lag, one sample of computation delay,
and velocity from one-sample encoder differences (1.53 rad/s a count at 1 kHz).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ..controllers import ControllerSpec, SMCParams
from ..metrics import chattering, step_info
from ..rigs.fractional.batch import SessionConfig
from ..rigs.fractional.experiment_keys import build_rig, rig_parameters, run_variants
from ..rigs.fractional.loads import LoadSpec, Pendulum
from ..trace import Trace
from ..waveforms import Waveform
from .base import Experiment, Value, common, key

PARAMETERS = common(10.0) + (
    key("target", math.pi / 2, "rad", "pendulum angle to hold (δ₁)"),
    key("pendulum.gravity", 2.0, "V", "emulated gravity g: load = g·sin θ (motor-volt equivalent)"),
    key("smc.a1", 1.0, "1/s", "sliding surface s = a₁x₁ + x₂", minimum=1e-6),
    key("smc.k", 4.0, "V", "switching gain of law 1, u = −k sgn s", minimum=0.0),
    key("smc.kv", 0.1, "V·s/rad", "law 2 velocity term", minimum=0.0),
    key("smc.kc", 2.0, "V", "law 2 gravity-cancelling term kc·cos x₁"),
    key("smc.ks", 2.0, "V", "law 2 switching gain", minimum=0.0),
) + rig_parameters(rig__velocity_source="encoder", rig__motor__amplifier_lag_s=5e-3,
                    rig__computation_delay=True, rig__velocity_window=1)


def _simulate(p: Mapping[str, Value]) -> dict[str, Trace]:
    load = LoadSpec(pendulum=Pendulum(gain_v=float(p["pendulum.gravity"])))
    reference = Waveform.constant(float(p["target"]))
    rig = build_rig(p)
    configs = {}
    for variant, law in (("smc", "switching"), ("smc-reduced", "reduced")):
        smc = SMCParams(law=law, a1=float(p["smc.a1"]), k=float(p["smc.k"]), kv=float(p["smc.kv"]),
                        kc=float(p["smc.kc"]), ks=float(p["smc.ks"]))
        configs[variant] = SessionConfig(rig=rig, reference=reference, load=load,
                                         controller=ControllerSpec(kind="smc", loop="position", smc=smc))
    traces = run_variants(configs, p)
    return {v: tr.with_columns({"surface": tr["smc.surface"]}, {"surface": "rad/s"}) for v, tr in traces.items()}


def _summarise(traces: dict[str, Trace], p: Mapping[str, Value]) -> dict[str, dict[str, float]]:
    target = float(p["target"])
    out = {}
    for variant, tr in traces.items():
        t = tr["t"]
        info = step_info(t, tr["position"], target, settle_band=0.05)
        tail = t >= t[-1] - 0.4 * (t[-1] - t[0])
        ch = chattering(t[tail], tr["control"][tail])
        out[variant] = {
            "settling_time_5pct_s": info.settling_time_s,
            "final_error_rad": float(np.mean(target - tr["position"][tail])),
            "switching_p2p_V": ch.amplitude_p2p,
            "switch_rate_hz": ch.switch_rate_hz,
        }
    return out


EXPERIMENT = Experiment(
    name="smc",
    title="Sliding-mode control of an emulated pendulum",
    variants=("smc", "smc-reduced"),
    parameters=PARAMETERS,
    simulate=_simulate,
    summarise=_summarise,
    columns=("t", "reference", "position", "velocity", "control", "disturbance", "surface", "theta"),
    figure=(("position", "position [rad]"), ("control", "control [V]")),
    units=(("reference", "rad"),),
)
