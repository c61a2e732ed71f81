"""LV emulation of a first-order (inertial) load (paper 000, §V-A, Figs. 6–8).

The drive pushes a ±10 N·m square wave of 2 s period into a dynamometer
whose load machine, under LV control, makes the shaft behave as
``J_T ω' = T_e − f_T ω`` with J_T, f_T the drive's own rotor plus the
desired load (0.1 + 0.08 kg·m², 0.001 + 0.01 N·m·s/rad). The rig itself is
heavier (0.4 kg·m²), so while accelerating the load machine pushes *with*
the drive. ``ideal`` is the same drive machine on a real such load;
``emulated`` reports its speed and position errors against it.

The ``ideal`` variant's load torque and current are what a perfect
dynamometer on this rig would need for the same motion.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..rigs.dynamic.experiment_keys import rig_parameters, run_pair, tracking_summary
from ..rigs.dynamic.loads import InertiaLoad
from ..rigs.dynamic.lv import LVParams
from ..trace import Trace
from .base import Experiment, Value, common, key

PARAMETERS = common(4.0) + rig_parameters() + (
    key("load.J", 0.08, "kg·m²", "desired load inertia, beside the drive's own", minimum=0.0),
    key("load.f", 0.01, "N·m·s/rad", "desired load viscous friction, beside the drive's own", minimum=0.0),
    key("lv.gain", 50.0, "1/s", "K_R: pulls the behaviour reference onto the trajectory's speed",
              minimum=0.0),
    key("lv.angle_gain", 0.0, "1/s²", "pulls it onto the trajectory's angle too (the position form)",
              minimum=0.0),
)


def _simulate(p: Mapping[str, Value]) -> dict[str, Trace]:
    load = InertiaLoad(inertia_kg_m2=float(p["load.J"]), friction_nm_s_per_rad=float(p["load.f"]))
    lv = LVParams(speed_gain_per_s=float(p["lv.gain"]), angle_gain_per_s2=float(p["lv.angle_gain"]),
                  g_hat_factor=float(p["lv.g_hat_factor"]))
    return run_pair(p, load, lv)


def apparent_load(t: np.ndarray, velocity: np.ndarray, shaft_torque: np.ndarray) -> tuple[float, float]:
    """(J, f) the drive feels beyond its own rotor: least squares of the
    transducer's torque on [ω', ω]."""
    accel = np.gradient(velocity, t)
    design = np.column_stack([accel, velocity])
    (j, f), *_ = np.linalg.lstsq(design, shaft_torque, rcond=None)
    return float(j), float(f)


def _summarise(traces: dict[str, Trace], p: Mapping[str, Value]) -> dict[str, dict[str, float]]:
    out = tracking_summary(traces, p)
    for variant, tr in traces.items():
        j, f = apparent_load(tr["t"], tr["velocity"], tr["transducer_torque"])
        out[variant]["apparent_load_J_kg_m2"] = j
        out[variant]["apparent_load_f_nm_s_per_rad"] = f
        out[variant]["final_velocity_rad_s"] = float(tr["velocity"][-1])
    return out


EXPERIMENT = Experiment(
    name="lv-inertia",
    title="Dynamic dynamometer: LV emulation of an inertial load",
    variants=("emulated", "ideal"),
    parameters=PARAMETERS,
    simulate=_simulate,
    summarise=_summarise,
    columns=("t", "drive_torque", "load_torque", "velocity", "position", "velocity_error", "position_error",
             "transducer_torque", "drive_current", "load_current", "trajectory_velocity", "measured_velocity"),
    figure=(("velocity", "velocity [rad/s]"), ("velocity_error", "speed error [rad/s]"),
            ("position_error", "position error [rad]"), ("load_torque", "load machine torque [N·m]")),
)
