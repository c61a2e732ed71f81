"""The instructor's answers: designed for each student's own specs on their true motor, checked on their bench.

The reference works each task as :mod:`.work` does, from the variant's true K and τ, with four tries on
the bench each averaged over four noise seeds: on every variant its answer is within a fraction of the
tolerances (tests/labs/builtin/test_pid_spec.py grades it on 100 drawn variants per task).

``PI_CODE`` is the built-in PID with Kd = 0 written as a student's controller: the same operations in the
same order, so it earns the tuned PI's grade, check for check (tests/labs/test_code_tasks.py).
:func:`pi_code` is it with other gains; ``PI_SPEED`` a PI for a fast speed loop, not anyone's spec.
"""

from __future__ import annotations

import copy
import functools
from typing import Any

import numpy as np

import labs
from labs.variants import VariantSource
from sim.settings import Values, number

from . import design as D
from . import work as W

PI_SPEED = {"kp": 4.0, "ki": 9.0, "kd": 0.0, "derivative_filter_rad_s": 100.0}
_PI_TEMPLATE = '''
class Controller:
    """A PI speed loop with the built-in PID's anti-windup: integrate unless the output is saturated
    in the direction the error pushes."""

    def reset(self, params):
        self.dt = params["sample_period_s"]
        self.u_min, self.u_max = params["u_min_v"], params["u_max_v"]
        self.kp, self.ki = {kp!r}, {ki!r}
        self.integral = 0.0

    def step(self, t, m):
        e = m.reference - m.velocity_rad_s
        raw = self.kp * e + self.integral
        u = min(max(raw, self.u_min), self.u_max)
        if u == raw or (raw > u) != (e > 0.0):
            self.integral += self.ki * e * self.dt
        return u
'''


def pi_code(kp: float, ki: float) -> str:
    """The PI above with these gains (typed once, in the template)."""
    return _PI_TEMPLATE.format(kp=kp, ki=ki)


PI_CODE = pi_code(PI_SPEED["kp"], PI_SPEED["ki"])
#: Up to five tries on the bench, each averaged over eight noise seeds, kept within a tenth of a point and 1 %.
ROUNDS, REPEATS, CLOSE = 5, 8, (0.1, 0.01)
TASKS = ("speed_step", "position_step", "load_step", "derivative_filter", "speed_code")
#: The derivative corner the sheet asks at least (its filter-corner check).
LOWEST_CORNER_RAD_S = 20.0


def true_plant(bench: Values, position: bool = False) -> D.Plant:
    return D.Plant(number(bench, "rig.motor.gain_rad_s_per_v"), number(bench, "rig.motor.time_constant_s"),
                   number(bench, "rig.tach.time_constant_s"), position)


def design(task_id: str, bench: Values, specs: dict[str, float], plant: D.Plant, sigma: float,
           rng: np.random.Generator, rounds: int, repeats: int, close: tuple[float, float] = W.CLOSE) -> dict[str, Any]:
    """The answer to ``task_id`` from a plant model, tried on ``bench``: what the reference and the honest
    student both submit, from the true and from their identified plant."""
    if task_id in ("speed_step", "speed_code"):
        g = W.tune_step(task_id, bench, specs, plant, rng, rounds, repeats, close=close)
        return {"code": pi_code(round(g.kp, 6), round(g.ki, 6))} if task_id == "speed_code" else g.setup()
    if task_id == "position_step":
        return W.tune_step(task_id, bench, specs, D.Plant(plant.gain, plant.tau_s, position=True), rng, rounds,
                           repeats, close=close).setup()
    if task_id == "load_step":
        return W.tune_load(bench, specs, plant, rng, rounds, repeats).setup()
    if task_id == "derivative_filter":
        return W.tune_filter(bench, specs, plant, sigma, rng, rounds, repeats, LOWEST_CORNER_RAD_S).setup(
            with_kd=False)
    raise KeyError(task_id)


#: The tachometer's noise per sample the reference designs for: its σ with the 12-bit ADC's rounding
#: (0.0098 rad/s a code, 1/√12 of it rms) added in quadrature.
TACH_SIGMA = float(np.hypot(0.01, 20.0 / 2048 / np.sqrt(12.0)))


def on_bench(task_id: str, bench: Values, specs: dict[str, float]) -> dict[str, Any]:
    """The reference's answer for ``specs`` on ``bench`` (a variant's, or the nominal rig's)."""
    return design(task_id, bench, specs, true_plant(bench), TACH_SIGMA, np.random.default_rng(0), ROUNDS, REPEATS,
                  CLOSE)


def _design_for(task_id: str, student: str, source: VariantSource | None) -> dict[str, Any]:
    sheet = labs.builtin_sheet("pid_tuning")
    return on_bench(task_id, labs.variant_setup(sheet, student, source),
                    labs.task_specs(sheet, sheet.task(task_id), student, source))


@functools.lru_cache(maxsize=4096)
def _offline(task_id: str, student: str) -> dict[str, Any]:
    return _design_for(task_id, student, None)


def answer(task_id: str, student: str, source: VariantSource | None = None) -> dict[str, Any]:
    """The answer for ``student``'s variant and specs (the sheet's offline draw, or ``source``'s)."""
    if task_id not in TASKS:
        raise KeyError(task_id)
    # A copy: a caller may change what it is handed; the offline draw's design is worth keeping (the audit
    # asks for each student's several times).
    return copy.deepcopy(_offline(task_id, student) if source is None else _design_for(task_id, student, source))
