"""An honest student of load_emulation: their own load set up, the gains designed from the LV loop and checked on
their bench.

The hook :mod:`labs.audit` calls: ``honest(task_id, bench, rng, specs) -> (answer, recording or None)``. The
inertia: the student reads that the emulated speed's error decays as e^(−K_ω t) once the load machine stops
saturating, so they start from K_ω = 1/τ for their spec's τ, run the visible kick on their own bench (its noise),
measure the recovery as the grader's sheet describes it (the error's fall from 0.3 to 0.03 rad/s) and correct
K_ω by the ratio once or twice. The backlash: the paper's gains, with their own shaft's stiffness and gap.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from sim.settings import Values

from ... import builtin_sheet
from ...metrics import Context
from ...runs import run_scenarios, scenario_setups
from ...submissions import Recording, parse_setup
from .graders import emulation_recovery_time_constant_s
from .reference import setup_for

#: Bench runs before submitting: the first design and up to two corrections.
TRIES = 3


def _measured_recovery(answer: dict[str, Any], bench: Values, specs: Mapping[str, float],
                       rng: np.random.Generator) -> float:
    sheet = builtin_sheet("load_emulation")
    task = sheet.task("inertia")
    visible = [s for s in scenario_setups(sheet, task, parse_setup(sheet, task, answer, bench), specs)
               if not s[0].hidden][:1]
    run = run_scenarios(sheet, task, visible, int(rng.integers(2**31)))[0]
    return emulation_recovery_time_constant_s(Context(run.setup, run.trace), from_s=0.2, to_s=1.0)


def honest(task_id: str, bench: Values, rng: np.random.Generator,
           specs: Mapping[str, float] | None = None) -> tuple[dict[str, Any], Recording | None]:
    if specs is None:
        raise KeyError(task_id)
    if task_id == "backlash":
        return setup_for(task_id, dict(specs)), None
    if task_id != "inertia":
        raise KeyError(task_id)
    kw = 1.0 / specs["recovery"]
    answer = setup_for(task_id, dict(specs), kw)
    for _ in range(TRIES):
        tau = _measured_recovery(answer, bench, specs, rng)
        if not np.isfinite(tau) or abs(tau / specs["recovery"] - 1.0) < 0.01:
            break
        kw *= tau / specs["recovery"]
        answer = setup_for(task_id, dict(specs), kw)
    return answer, None
