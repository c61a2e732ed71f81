"""LV emulation of a compliant shaft with gearbox backlash (paper 000, §V-B, Figs. 9–13).

The desired system is the drive's rotor, a shaft of stiffness K through a
1:1 gearbox with backlash α, and a load inertia:
``J_d θ_d'' + f_d θ_d' + K x = T_e``, ``J_L θ_L'' + f_L θ_L' = K x``,
``x = deadzone(θ_d − θ_L, α)``. The LV controller's trajectory system is
that fourth-order model; its behaviour model is the drive side with the
switch of eq. (8), so its shaft torque is exactly zero while the gap is
open — the flat stretches of the paper's Fig. 9. ``shaft_torque`` is that
model torque (``emulated``) or the real shaft's (``ideal``);
``transducer_torque`` is what the rig's transducer reads.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..metrics import flat_intervals
from ..rigs.dynamic.experiment_keys import rig_parameters, run_pair, tracking_summary
from ..rigs.dynamic.loads import BacklashShaftLoad
from ..rigs.dynamic.lv import LVParams
from ..trace import Trace
from .base import Experiment, Value, common, key

PARAMETERS = common(4.0) + rig_parameters() + (
    key("shaft.K", 50.0, "N·m/rad", "shaft stiffness K", minimum=1e-3),
    key("backlash.alpha", 0.02, "rad", "backlash: no torque while |θ_d − θ_L| < α", minimum=0.0),
    key("load.J", 0.3, "kg·m²", "inertia J_L beyond the shaft", minimum=1e-4),
    key("load.f", 0.0015, "N·m·s/rad", "viscous friction f_L beyond the shaft", minimum=0.0),
    key("lv.gain", 200.0, "1/s", "speed gain pulling the behaviour reference onto T", minimum=0.0),
    key("lv.angle_gain", 2000.0, "1/s²", "angle gain pulling the behaviour reference onto T",
              minimum=0.0),
)


def _simulate(p: Mapping[str, Value]) -> dict[str, Trace]:
    load = BacklashShaftLoad(stiffness_nm_per_rad=float(p["shaft.K"]), backlash_rad=float(p["backlash.alpha"]),
                             inertia_kg_m2=float(p["load.J"]), friction_nm_s_per_rad=float(p["load.f"]))
    lv = LVParams(speed_gain_per_s=float(p["lv.gain"]), angle_gain_per_s2=float(p["lv.angle_gain"]),
                  g_hat_factor=float(p["lv.g_hat_factor"]))
    return run_pair(p, load, lv)


def _summarise(traces: dict[str, Trace], p: Mapping[str, Value]) -> dict[str, dict[str, float]]:
    out = tracking_summary(traces, p)
    for variant, tr in traces.items():
        # tol = 0: the backlash's shaft torque is exactly zero in the gap, nowhere else.
        lengths = np.array([iv.length_s for iv in flat_intervals(tr["t"], tr["shaft_torque"])])
        out[variant].update({
            "flat_intervals": float(len(lengths)),
            "shortest_flat_s": float(lengths.min()) if len(lengths) else 0.0,
            "longest_flat_s": float(lengths.max()) if len(lengths) else 0.0,
            "peak_shaft_torque_nm": float(np.max(np.abs(tr["shaft_torque"]))),
        })
    em = traces["emulated"]
    out["emulated"]["transducer_vs_model_rms_nm"] = float(np.sqrt(np.mean(
        (em["transducer_torque"] - em["shaft_torque"]) ** 2)))
    return out


EXPERIMENT = Experiment(
    name="lv-backlash",
    title="Dynamic dynamometer: LV emulation of a compliant shaft with backlash",
    variants=("emulated", "ideal"),
    parameters=PARAMETERS,
    simulate=_simulate,
    summarise=_summarise,
    columns=("t", "drive_torque", "load_torque", "shaft_torque", "transducer_torque", "velocity", "position",
             "velocity_error", "position_error", "gap", "load_side_velocity", "drive_current", "load_current"),
    figure=(("shaft_torque", "shaft torque [N·m]"), ("velocity", "velocity [rad/s]"),
            ("velocity_error", "speed error [rad/s]"), ("load_torque", "load machine torque [N·m]")),
)
