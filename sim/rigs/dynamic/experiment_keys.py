"""The keys the dynamic-dynamometer experiments share, and the runs they build.

The rig's keys are its own settings (``rig.*`` of :mod:`sim.rigs.dynamic.settings`),
by the same paths as in the API; the drive's torque demand and the load to
emulate are the paper's quantities, each experiment's own.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ...settings import Setting, Value, number, whole
from ...trace import Trace
from ...waveforms import Waveform
from . import settings as DS
from .batch import DynamicSessionConfig, simulate, simulate_ideal
from .loads import LoadModel
from .lv import LVParams
from .params import DynamicRigParams

_AMPLITUDE = "the drive's torque demand: a square wave ±this"
_PERIOD = "period of the drive's square wave (starts high)"
_G_HAT = "ĝ as a multiple of the rig's true input gain 1/J_rig"


def rig_parameters() -> tuple[Setting, ...]:
    """Every ``rig.*`` setting as an experiment key, and the drive's demand and the LV gain they share."""
    return tuple(DS.SETTINGS.under("rig")) + (
        Setting("drive.amplitude", "float", 10.0, _AMPLITUDE, _AMPLITUDE, "N·m", minimum=0.0),
        Setting("drive.period", "float", 2.0, _PERIOD, _PERIOD, "s", minimum=1e-3),
        Setting("lv.g_hat_factor", "float", 1.2, _G_HAT, _G_HAT, "", minimum=0.51, maximum=100.0),
    )


def build_rig(p: Mapping[str, Value]) -> DynamicRigParams:
    return DS.rig_params({s.path: p[s.path] for s in DS.SETTINGS.under("rig")})


def run_pair(p: Mapping[str, Value], load: LoadModel, lv: LVParams) -> dict[str, Trace]:
    """The LV-emulated rig and the ideal (real load), with their differences."""
    amplitude = number(p, "drive.amplitude")
    config = DynamicSessionConfig(rig=build_rig(p), load=load, lv=lv,
                                  drive_torque=Waveform.square(-amplitude, amplitude, number(p, "drive.period")))
    duration = number(p, "duration")
    emulated = simulate(config, duration, seed=whole(p, "seed"))
    ideal = simulate_ideal([config], duration)[0]
    emulated = emulated.with_columns(
        {"velocity_error": emulated["velocity"] - ideal["velocity"],
         "position_error": emulated["position"] - ideal["position"]},
        {"velocity_error": "rad/s", "position_error": "rad"})
    return {"emulated": emulated, "ideal": ideal}


def tracking_summary(traces: dict[str, Trace], p: Mapping[str, Value]) -> dict[str, dict[str, float]]:
    """What every LV experiment reports: how well, and at what current."""
    em = traces["emulated"]
    rig = build_rig(p)
    limit = rig.load.current_limit_a
    u_max = rig.load.torque_limit_nm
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
                                      * rig.sample_period_s),
    })
    return out
