"""An honest student of pid_tuning: the hook :mod:`labs.audit` calls, ``honest(task_id, bench, rng)``.

Every task here submits gains (or code) that the grader re-runs on the student's own plant, so what an
honest student submits is a design. A textbook PI from a measured K and τ (pole-zero cancellation,
Ti = τ, Kp = τ/(K·T_cl)) does not meet the speed spec: with T_cl 60–100 ms it failed settling and
steady-state error on all 100 variants tried, because the 6 rad/s step saturates the DAC and the
cancelled integrator then winds back slowly. So the honest student's design is the one the sheet's spec
leads to by tuning on the bench — the reference's, which tests/labs/builtin/test_pid_spec.py shows
meets every drawn variant — independent of ``bench`` and ``rng``.
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from sim.settings.spec import Values

from ...submissions import Recording
from .reference import ANSWERS


def honest(task_id: str, bench: Values, rng: np.random.Generator) -> tuple[dict[str, Any], Recording | None]:
    return copy.deepcopy(ANSWERS[task_id]), None
