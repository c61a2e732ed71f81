"""An honest student of load_emulation: the LV gains a student arrives at from the paper and the sheet.

The hook :mod:`labs.audit` calls: ``honest(task_id, bench, rng) -> (answer, recording or None)``. What is
measured here is the rig's response to the gains, which the grader re-runs itself, so the honest answer
is a design, not a reading: K_ω = 400/s for the inertia (a recovery time constant of 2.5 ms, ten times the
default's speed, with K_ω·period = 0.04 far from ringing) and the paper's 200/s, 2000/s² for the backlash
shaft. Neither depends on the bench: the inertia and stiffness enter the LV update through the desired
load's model, which the rig already holds.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from sim.settings.spec import Values

from ...submissions import Recording

GAINS = {"inertia": {"speed_gain_per_s": 400.0, "angle_gain_per_s2": 0.0, "g_hat_factor": 1.2},
         "backlash": {"speed_gain_per_s": 200.0, "angle_gain_per_s2": 2000.0, "g_hat_factor": 1.2}}


def honest(task_id: str, bench: Values, rng: np.random.Generator) -> tuple[dict[str, Any], Recording | None]:
    return {"setup": {"controller": {"lv": dict(GAINS[task_id])}}}, None
