"""Parameter keys the dynamic-dynamometer experiments share, and the runs they build."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..controllers.lv import LVParams
from ..dynamic import DynamicSessionConfig, simulate, simulate_ideal
from ..dynamic_params import SPEED_SOURCES, DCMachineParams, DynamicRigParams, TorqueTransducerParams
from ..lv_loads import LoadModel
from ..trace import Trace
from ..waveforms import Waveform
from .base import Parameter, Value, common


def rig_parameters() -> tuple[Parameter, ...]:
    return common(4.0, 1.0e-4) + (
        Parameter("drive.amplitude", 10.0, "N·m", "the drive's torque demand: a square wave ±this", minimum=0.0),
        Parameter("drive.period", 2.0, "s", "period of the drive's square wave (starts high)", minimum=1e-3),
        Parameter("drive.J", 0.1, "kg·m²", "drive machine's rotor inertia (the desired load's drive side too)",
                  minimum=1e-4),
        Parameter("drive.f", 0.001, "N·m·s/rad", "drive machine's viscous friction", minimum=0.0),
        Parameter("drive.current_limit", 15.0, "A", "drive machine's current limit", minimum=0.1),
        Parameter("dyno.J", 0.3, "kg·m²", "load machine's (the dynamometer's own) rotor inertia", minimum=1e-4),
        Parameter("dyno.f", 0.0015, "N·m·s/rad", "load machine's viscous friction", minimum=0.0),
        Parameter("dyno.current_limit", 40.0, "A", "load machine's current limit", minimum=0.1),
        Parameter("bus.voltage", 450.0, "V", "what either chopper can put across its armature", minimum=1.0),
        Parameter("speed.source", "ideal", "", "ideal: true angle/speed/acceleration (the paper's assumption); "
                  "encoder: observer on the 10-bit encoder", choices=SPEED_SOURCES),
        Parameter("encoder.counts", 1024, "counts/rev", "absolute encoder resolution", minimum=2),
        Parameter("observer.bandwidth", 10.0, "rad/s", "speed observer's poles (encoder source)", minimum=0.1,
                  maximum=5000.0),
        Parameter("transducer.noise", 0.0, "N·m", "torque transducer noise (σ)", minimum=0.0),
        Parameter("transducer.quantised", False, "", "12-bit converter on the ±100 N·m transducer"),
        Parameter("lv.g_hat_factor", 1.2, "", "ĝ as a multiple of the rig's true input gain 1/J_rig",
                  minimum=0.51, maximum=100.0),
    )


def build_rig(p: Mapping[str, Value]) -> DynamicRigParams:
    bus = float(p["bus.voltage"])
    return DynamicRigParams(
        drive=DCMachineParams(current_limit_a=float(p["drive.current_limit"]), bus_voltage_v=bus,
                              inertia_kg_m2=float(p["drive.J"]), friction_nm_s_per_rad=float(p["drive.f"])),
        load=DCMachineParams(current_limit_a=float(p["dyno.current_limit"]), bus_voltage_v=bus,
                             inertia_kg_m2=float(p["dyno.J"]), friction_nm_s_per_rad=float(p["dyno.f"])),
        transducer=TorqueTransducerParams(noise_nm=float(p["transducer.noise"]),
                                          quantised=bool(p["transducer.quantised"])),
        encoder_counts_per_rev=int(p["encoder.counts"]),
        sample_period_s=float(p["sample_period"]),
        speed_source=str(p["speed.source"]),
        observer_bandwidth_rad_s=float(p["observer.bandwidth"]),
    )


def run_pair(p: Mapping[str, Value], load: LoadModel, lv: LVParams) -> dict[str, Trace]:
    """The LV-emulated rig and the ideal (real load), with their differences."""
    amplitude = float(p["drive.amplitude"])
    config = DynamicSessionConfig(rig=build_rig(p), load=load, lv=lv,
                                  drive_torque=Waveform.square(-amplitude, amplitude, float(p["drive.period"])))
    duration = float(p["duration"])
    emulated = simulate(config, duration, seed=int(p["seed"]))
    ideal = simulate_ideal([config], duration)[0]
    emulated = emulated.with_columns(
        {"velocity_error": emulated["velocity"] - ideal["velocity"],
         "position_error": emulated["position"] - ideal["position"]},
        {"velocity_error": "rad/s", "position_error": "rad"})
    return {"emulated": emulated, "ideal": ideal}


def tracking_summary(traces: dict[str, Trace], p: Mapping[str, Value]) -> dict[str, dict[str, float]]:
    """What every LV experiment reports: how well, and at what current."""
    em = traces["emulated"]
    limit = float(p["dyno.current_limit"])
    u_max = build_rig(p).load.torque_limit_nm
    out = {}
    for variant, tr in traces.items():
        out[variant] = {"peak_load_current_a": float(np.max(np.abs(tr["load_current"]))),
                        "load_current_limit_a": limit,
                        "peak_drive_current_a": float(np.max(np.abs(tr["drive_current"])))}
    out["emulated"].update({
        "max_speed_error_rad_s": float(np.max(np.abs(em["velocity_error"]))),
        "rms_speed_error_rad_s": float(np.sqrt(np.mean(em["velocity_error"] ** 2))),
        "max_position_error_rad": float(np.max(np.abs(em["position_error"]))),
        # Time the load machine spent pinned at its limit: where the emulation
        # stops being the desired load, whatever the LV gains.
        "time_at_load_limit_s": float(np.count_nonzero(np.abs(em["load_command"]) >= u_max * (1.0 - 1e-12))
                                      * float(p["sample_period"])),
    })
    return out
