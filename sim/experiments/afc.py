"""AFC: a PID velocity loop rejecting a sinusoidal brake load (paper 001, §IV-A).

Setpoint 6 rad/s, PID 12/4/4, load ``d = 2.5 + 2 sin(2t)`` V. AFC adds
``θ₁ cos ω₁t + θ₂ sin ω₁t`` and learns θ → the load's Fourier coefficients.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ..controllers import AFCParams, ControllerSpec, PIDParams
from ..metrics import lockin_amplitude
from ..rigs.fractional.batch import SessionConfig
from ..rigs.fractional.experiment_keys import build_rig, last_periods, rig_parameters, run_variants
from ..rigs.fractional.loads import LoadSpec
from ..trace import Trace
from ..waveforms import Waveform
from .base import Experiment, Value, common, key

PARAMETERS = common(60.0) + (
    key("setpoint", 6.0, "rad/s", "velocity reference"),
    key("disturbance.offset", 2.5, "V", "constant part of the brake load (motor-volt equivalent)"),
    key("disturbance.amplitude", 2.0, "V", "amplitude of the sinusoidal load"),
    key("disturbance.omega", 2.0, "rad/s", "frequency ω₁ of the load, known to AFC", minimum=1e-3),
    key("disturbance.phase", 0.0, "rad", "phase of the sinusoidal load"),
    key("afc.gain", 10.0, "1/(V·s)", "adaptation gain g", minimum=0.0),
    key("pid.kp", 12.0, "V/(rad/s)", "proportional gain"),
    key("pid.ki", 4.0, "V/rad", "integral gain"),
    key("pid.kd", 4.0, "V·s²/rad", "derivative gain (filtered, on the measurement)"),
    key("pid.filter", 20.0, "rad/s", "derivative filter N", minimum=1e-3),
) + rig_parameters()


def _simulate(p: Mapping[str, Value]) -> dict[str, Trace]:
    pid = PIDParams(kp=float(p["pid.kp"]), ki=float(p["pid.ki"]), kd=float(p["pid.kd"]),
                    derivative_filter_rad_s=float(p["pid.filter"]))
    omega = float(p["disturbance.omega"])
    load = LoadSpec(profile=Waveform.sine(float(p["disturbance.amplitude"]), omega,
                                          offset=float(p["disturbance.offset"]),
                                          phase_rad=float(p["disturbance.phase"])))
    rig = build_rig(p)
    reference = Waveform.constant(float(p["setpoint"]))
    configs = {
        variant: SessionConfig(rig=rig, reference=reference, load=load,
                               controller=ControllerSpec(kind=kind, loop="velocity", pid=pid,
                                                         afc=AFCParams(omega, float(p["afc.gain"]))))
        for variant, kind in (("baseline", "pid"), ("afc", "afc"))
    }
    traces = run_variants(configs, p)
    return {v: tr.with_columns({"theta1": tr["afc.theta1"], "theta2": tr["afc.theta2"]}, {"theta1": "V", "theta2": "V"})
            for v, tr in traces.items()}


def _summarise(traces: dict[str, Trace], p: Mapping[str, Value]) -> dict[str, dict[str, float]]:
    omega = float(p["disturbance.omega"])
    period = 2 * math.pi / omega
    out = {}
    for variant, tr in traces.items():
        t = tr["t"]
        # Whole periods in the last third, so the lock-in does not leak.
        count = max(1, int((t[-1] - t[0]) / 3 / period))
        m = last_periods(t, period, count)
        out[variant] = {
            "error_amplitude_rad_s": lockin_amplitude(t[m], tr["error"][m], omega),
            "error_rms_rad_s": float(np.sqrt(np.mean(tr["error"][m] ** 2))),
            "theta1_V": float(tr["theta1"][-1]),
            "theta2_V": float(tr["theta2"][-1]),
        }
    out["afc"]["expected_theta1_V"] = float(p["disturbance.amplitude"]) * math.sin(float(p["disturbance.phase"]))
    out["afc"]["expected_theta2_V"] = float(p["disturbance.amplitude"]) * math.cos(float(p["disturbance.phase"]))
    return out


EXPERIMENT = Experiment(
    name="afc",
    title="Adaptive feedforward cancellation of a sinusoidal load",
    variants=("baseline", "afc"),
    parameters=PARAMETERS,
    simulate=_simulate,
    summarise=_summarise,
    columns=("t", "reference", "velocity", "control", "disturbance", "error", "theta1", "theta2", "omega"),
    figure=(("velocity", "velocity [rad/s]"), ("error", "error [rad/s]"), ("control", "control [V]"),
            ("theta2", "θ₂ [V]")),
    units=(("reference", "rad/s"), ("error", "rad/s")),
)
