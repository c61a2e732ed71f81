"""Parameter keys every fractional-rig experiment shares, and the rig they build."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace

import numpy as np

from ..brake import MODES, BrakeParams
from ..daq import DaqParams
from ..encoder import EncoderParams
from ..fractional import FractionalBatch, SessionConfig
from ..motor import MotorParams
from ..rig_params import VELOCITY_SOURCES, FractionalRigParams
from ..tachometer import TachParams
from ..trace import Trace
from .base import Parameter, Value


def rig_parameters(velocity_source: str = "tach", brake_mode: str = "emulated",
                   amplifier_lag_s: float | None = None, delay: bool = False,
                   velocity_window: int = 10) -> tuple[Parameter, ...]:
    lag = MotorParams().amplifier_lag_s if amplifier_lag_s is None else amplifier_lag_s
    return (
        Parameter("brake.mode", brake_mode, "", "emulated: signed load; physical: real brake (resists only, "
                  "coil lag, hysteresis)", choices=MODES),
        Parameter("motor.gain", 1.52, "rad/s/V", "true DC gain K of the motor", minimum=0.01),
        Parameter("motor.tau", 1.01, "s", "true mechanical time constant τ", minimum=0.01),
        Parameter("amplifier.lag", lag, "s", "amplifier first-order lag (unmodelled dynamics)", minimum=1e-6),
        Parameter("delay", delay, "", "one sample of computation delay"),
        Parameter("quantisation", True, "", "12-bit ADC/DAC quantisation and clipping"),
        Parameter("encoder.lines", 1024, "", "encoder lines (×4 quadrature)", minimum=1),
        Parameter("tach.noise", TachParams().noise_rad_per_s, "rad/s", "tachometer ripple (σ)", minimum=0.0),
        Parameter("velocity.source", velocity_source, "", "what the controller uses as velocity",
                  choices=VELOCITY_SOURCES),
        Parameter("velocity.window", velocity_window, "samples", "encoder-difference window", minimum=1, maximum=64),
    )


def build_rig(p: Mapping[str, Value]) -> FractionalRigParams:
    return FractionalRigParams(
        motor=replace(MotorParams(), gain_rad_s_per_v=float(p["motor.gain"]), time_constant_s=float(p["motor.tau"]),
                      amplifier_lag_s=float(p["amplifier.lag"])),
        brake=BrakeParams(mode=str(p["brake.mode"])),
        encoder=EncoderParams(lines=int(p["encoder.lines"])),
        tach=TachParams(noise_rad_per_s=float(p["tach.noise"])),
        daq=DaqParams(enabled=bool(p["quantisation"])),
        sample_period_s=float(p["sample_period"]),
        computation_delay=bool(p["delay"]),
        velocity_source=str(p["velocity.source"]),
        velocity_window=int(p["velocity.window"]),
    )


def run_variants(configs: dict[str, SessionConfig], p: Mapping[str, Value]) -> dict[str, Trace]:
    """All variants of an experiment in one batch, sharing the seed."""
    names = list(configs)
    traces = []
    for name in names:
        # Same seed per variant: the variants differ by the controller only.
        batch = FractionalBatch([configs[name]], np.random.default_rng(int(p["seed"])))
        traces.append(batch.run(float(p["duration"]))[0])
    return dict(zip(names, traces))


def last_periods(t: np.ndarray, period_s: float, count: int = 1) -> np.ndarray:
    """Mask of the last ``count`` whole periods of a trace."""
    end = t[-1] + (t[1] - t[0])
    return t >= end - count * period_s - 1e-9
