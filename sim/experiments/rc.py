"""Repetitive control of a periodic position reference under a periodic load
(paper 001, §IV-B).

Position plant ``1.52/(s(1.01s+1))``, ``r = 2π sin(2πt/20)``,
``d = 2.5 + 2 sin(2πt/10)``; the least common period P = 20 s. Plug-in RC
``w = q e^(−sP)(w + e)``, ``q = ωc/(s+ωc)``, on a PID 12/4/4 base loop.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ..controllers import ControllerSpec, PIDParams, RCParams
from ..metrics import peak, rms
from ..rigs.fractional.batch import SessionConfig
from ..rigs.fractional.experiment_keys import build_rig, last_periods, rig_parameters, run_variants
from ..rigs.fractional.loads import LoadSpec
from ..trace import Trace
from ..waveforms import Waveform
from .base import Experiment, Value, common, key


def _rms_or_nan(x: np.ndarray) -> float:
    """A run shorter than the window has no figure, not a warning."""
    return rms(x) if len(x) else float("nan")


CUTOFFS = (4.0, 8.0, 16.0)

PARAMETERS = common(200.0) + (
    key("reference.amplitude", 2 * math.pi, "rad", "amplitude of the sinusoidal position reference"),
    key("reference.period", 20.0, "s", "period of the reference", minimum=1e-2),
    key("disturbance.offset", 2.5, "V", "constant part of the brake load (motor-volt equivalent)"),
    key("disturbance.amplitude", 2.0, "V", "amplitude of the periodic load"),
    key("disturbance.period", 10.0, "s", "period of the load", minimum=1e-2),
    key("rc.period", 20.0, "s", "period P the repetitive controller learns over", minimum=1e-2),
    key("rc.gain", 1.0, "", "learning gain on the stored error", minimum=0.0),
    key("pid.kp", 12.0, "V/rad", "proportional gain"),
    key("pid.ki", 4.0, "V/(rad·s)", "integral gain"),
    key("pid.kd", 4.0, "V·s/rad", "derivative gain (filtered, on the measurement)"),
    # N = 100 rad/s: position from the encoder is clean enough, and at
    # N = 20 the filter's lag eats the margin ωc = 16 rad/s needs.
    key("pid.filter", 100.0, "rad/s", "derivative filter N", minimum=1e-3),
    key("pid.derivative_on", "error", "", "derivative on the tracking error (phase lead on the "
              "reference) or on the measurement", choices=("error", "measurement")),
) + rig_parameters()


def _simulate(p: Mapping[str, Value]) -> dict[str, Trace]:
    pid = PIDParams(kp=float(p["pid.kp"]), ki=float(p["pid.ki"]), kd=float(p["pid.kd"]),
                    derivative_filter_rad_s=float(p["pid.filter"]), derivative_on=str(p["pid.derivative_on"]))
    reference = Waveform.sine(float(p["reference.amplitude"]), 2 * math.pi / float(p["reference.period"]))
    load = LoadSpec(profile=Waveform.sine(float(p["disturbance.amplitude"]),
                                          2 * math.pi / float(p["disturbance.period"]),
                                          offset=float(p["disturbance.offset"])))
    rig = build_rig(p)
    base = SessionConfig(rig=rig, reference=reference, load=load,
                         controller=ControllerSpec(kind="pid", loop="position", pid=pid))
    configs = {"baseline": base}
    for wc in CUTOFFS:
        rc = RCParams(period_s=float(p["rc.period"]), cutoff_rad_s=wc, gain=float(p["rc.gain"]))
        configs[f"rc-wc{wc:g}"] = SessionConfig(
            rig=rig, reference=reference, load=load,
            controller=ControllerSpec(kind="rc", loop="position", pid=pid, rc=rc))
    return run_variants(configs, p)


def max_q_sensitivity(p: Mapping[str, Value], cutoff_rad_s: float) -> float:
    """``max_ω |q(jω) S(jω)|`` of the continuous base loop: below 1 the RC loop is stable."""
    w = np.logspace(-3, 4, 20000)
    s = 1j * w
    kp, ki, kd, n = (float(p[k]) for k in ("pid.kp", "pid.ki", "pid.kd", "pid.filter"))
    c = kp + ki / s + kd * s * n / (s + n)
    plant = float(p["rig.motor.gain_rad_s_per_v"]) / (s * (float(p["rig.motor.time_constant_s"]) * s + 1))
    # The loop gain, and so S = 1/(1 + C P), is the same whichever signal the
    # derivative acts on; only the reference path differs.
    q = cutoff_rad_s / (s + cutoff_rad_s)
    return float(np.max(np.abs(q / (1 + c * plant))))


def _summarise(traces: dict[str, Trace], p: Mapping[str, Value]) -> dict[str, dict[str, float]]:
    period = float(p["rc.period"])
    out = {}
    for variant, tr in traces.items():
        t = tr["t"]
        last = last_periods(t, period, 1)
        first = (t >= period) & (t < 2 * period)
        out[variant] = {
            "last_period_rms_error_rad": _rms_or_nan(tr["error"][last]),
            "second_period_rms_error_rad": _rms_or_nan(tr["error"][first]),
            "last_period_peak_error_rad": peak(tr["error"][last]) if last.any() else float("nan"),
            "peak_control_V": peak(tr["control"]),
        }
        if variant != "baseline":
            out[variant]["max_qS"] = max_q_sensitivity(p, float(variant.removeprefix("rc-wc")))
    return out


EXPERIMENT = Experiment(
    name="rc",
    title="Repetitive control of a periodic reference under a periodic load",
    variants=("baseline",) + tuple(f"rc-wc{wc:g}" for wc in CUTOFFS),
    parameters=PARAMETERS,
    simulate=_simulate,
    summarise=_summarise,
    columns=("t", "reference", "position", "control", "disturbance", "error", "theta"),
    figure=(("position", "position [rad]"), ("error", "error [rad]"), ("control", "control [V]")),
    units=(("reference", "rad"), ("error", "rad")),
)
