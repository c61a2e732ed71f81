"""The instructor's LV setups: the student's own load (their specs) and the gains that meet them.

For the inertia, K_ω is the recovery the spec asks for, 1/τ: once the load machine stops saturating after the
kick, the emulated speed's error decays as e^(−K_ω t) (measured 1/K_ω within 2.5 % over the spec's 3–20 ms), and
no angle gain — chasing the angle lost while the load machine was saturated would saturate it again. For the
backlash shaft the angle is what places the gap, so K_θ joins K_ω at the paper's 200/s and 2000/s².
"""

from __future__ import annotations

from typing import Any

from ... import builtin_sheet
from ...variants import VariantSource, task_specs

BACKLASH_GAINS = {"speed_gain_per_s": 200.0, "angle_gain_per_s2": 2000.0, "g_hat_factor": 1.2}


def setup_for(task_id: str, specs: dict[str, float], speed_gain_per_s: float | None = None) -> dict[str, Any]:
    """The setup that emulates the load ``specs`` ask for (``speed_gain_per_s``: the inertia's K_ω, else 1/τ)."""
    if task_id == "inertia":
        kw = 1.0 / specs["recovery"] if speed_gain_per_s is None else speed_gain_per_s
        return {"setup": {"controller": {"lv": {"speed_gain_per_s": kw, "angle_gain_per_s2": 0.0,
                                                "g_hat_factor": 1.2}},
                          "load": {"inertia": {"inertia_kg_m2": specs["inertia"]}}}}
    if task_id == "backlash":
        return {"setup": {"controller": {"lv": dict(BACKLASH_GAINS)},
                          "load": {"backlash": {"stiffness_nm_per_rad": specs["stiffness"],
                                                "backlash_rad": specs["gap"]}}}}
    raise KeyError(task_id)


def answer(task_id: str, student: str, source: VariantSource | None = None) -> dict[str, Any]:
    sheet = builtin_sheet("load_emulation")
    return setup_for(task_id, task_specs(sheet, sheet.task(task_id), student, source))
