"""The registry of what a check can measure, and the generic measures.

A check in a sheet names a *metric* (a function of the run's traces or of
the answer) and, for answers, may compare it with a *truth* (a function of
the student's variant). Both are registered here by name, so a sheet stays
data: an uploaded sheet can only use what is registered, never ship code.
The built-in labs register their own in ``labs/builtin/<id>/graders.py``.

A metric takes a :class:`Context` and its sheet ``args`` as keywords, and
returns a float (NaN when the run never got there: a step that never
settles has no settling time, and fails its check).
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from sim import metrics as M
from sim.settings import Value, number, whole
from sim.trace import Trace

Needs = Literal["run", "answer", "recording", "any"]


@dataclass(frozen=True)
class Context:
    """What a metric may look at: the setup in force, the run (if any), the answer (if any)."""

    setup: Mapping[str, Value]
    trace: Trace | None = None
    baseline: Trace | None = None
    answer: Mapping[str, Any] = field(default_factory=dict)
    scenario: str = ""
    #: The task's specs as the student drew them (``{name: value}``).
    specs: Mapping[str, float] = field(default_factory=dict)

    def run(self) -> Trace:
        if self.trace is None:
            raise TypeError("this metric needs a run")
        return self.trace

    def num(self, path: str) -> float:
        """The number at ``path`` of the setup in force (a SettingError naming it if it is not one)."""
        return number(self.setup, path)

    def whole(self, path: str) -> int:
        return whole(self.setup, path)


@dataclass(frozen=True)
class Metric:
    name: str
    fn: Callable[..., float]
    needs: Needs
    unit: str
    label: str
    #: The value is the answer's distance from the student's hidden values: never shown to them (labs.visible).
    distance: bool = False

    def bind_error(self, args: Mapping[str, Any]) -> str | None:
        """Why ``args`` do not fit this metric's keywords (None if they do)."""
        try:
            inspect.signature(self.fn).bind(None, **args)
        except TypeError as exc:
            return str(exc)
        return None


METRICS: dict[str, Metric] = {}
TRUTHS: dict[str, Callable[[Context], float]] = {}
#: Truths the student knows already (what they asked for): shown beside their result. Every other truth is
#: their variant's hidden value or the answer itself, and the student's view never shows it (labs.visible).
PUBLIC_TRUTHS: set[str] = set()
#: Per truth, what a wrong answer may have come from: ``hint(answer, truth)`` → a sentence naming the mistake
#: it matches ("" for none). Said beside the verdict, never a number (labs.visible keeps it, and only it).
HINTS: dict[str, Callable[[float, float], str]] = {}


def metric(name: str, needs: Needs, unit: str = "", label: str = "",
           distance: bool = False) -> Callable[[Callable[..., float]], Callable[..., float]]:
    def register(fn: Callable[..., float]) -> Callable[..., float]:
        if name in METRICS:
            raise AssertionError(f"metric {name} registered twice")
        METRICS[name] = Metric(name, fn, needs, unit, label or name.replace("_", " ").capitalize(), distance)
        return fn
    return register


def truth(name: str, public: bool = False) -> Callable[[Callable[[Context], float]], Callable[[Context], float]]:
    """Register a truth a check compares with; ``public``: the student knows it (e.g. the load they asked)."""
    def register(fn: Callable[[Context], float]) -> Callable[[Context], float]:
        if name in TRUTHS:
            raise AssertionError(f"truth {name} registered twice")
        TRUTHS[name] = fn
        if public:
            PUBLIC_TRUTHS.add(name)
        return fn
    return register


def hint(truth_name: str) -> Callable[[Callable[[float, float], str]], Callable[[float, float], str]]:
    """Register what a failed answer compared with ``truth_name`` matches (a known mistake), in one sentence."""
    def register(fn: Callable[[float, float], str]) -> Callable[[float, float], str]:
        if truth_name in HINTS:
            raise AssertionError(f"hint for {truth_name} registered twice")
        HINTS[truth_name] = fn
        return fn
    return register


def _step(ctx: Context, signal: str, start_s: float, band_pct: float = 2.0) -> M.StepInfo:
    tr = ctx.run()
    t = tr["t"]
    after = t >= start_s
    target = float(tr["reference"][after][-1])
    initial = float(tr["reference"][~after][-1]) if (~after).any() else 0.0
    return M.step_info(t[after], tr[signal][after], target, initial, settle_band=band_pct / 100.0)


@metric("overshoot_pct", "run", "%", "Overshoot")
def overshoot_pct(ctx: Context, signal: str = "velocity", start_s: float = 0.0) -> float:
    """Peak beyond the step's final reference, as a percentage of the step."""
    return _step(ctx, signal, start_s).overshoot_pct


@metric("settling_time_s", "run", "s", "Settling time")
def settling_time_s(ctx: Context, signal: str = "velocity", start_s: float = 0.0, band_pct: float = 2.0) -> float:
    """Time from the step until the response stays within ±band of the step; NaN if it never does."""
    return _step(ctx, signal, start_s, band_pct).settling_time_s


@metric("rise_time_s", "run", "s", "Rise time")
def rise_time_s(ctx: Context, signal: str = "velocity", start_s: float = 0.0) -> float:
    """Time from the first sample at 10 % of the step to the first at 90 % (after ``start_s``); NaN if never."""
    return _step(ctx, signal, start_s).rise_time_s


@metric("steady_state_error_pct", "run", "%", "Steady-state error")
def steady_state_error_pct(ctx: Context, signal: str = "velocity", tail_s: float = 0.2) -> float:
    """|reference − mean of the last ``tail_s``| as a percentage of the final reference."""
    tr = ctx.run()
    tail = tr["t"] >= tr["t"][-1] - tail_s
    r = float(tr["reference"][-1])
    return abs(r - float(np.mean(tr[signal][tail]))) / abs(r) * 100.0 if r else float("nan")


@metric("max_dip", "run", "", "Largest dip")
def max_dip(ctx: Context, signal: str = "velocity", start_s: float = 0.0) -> float:
    """The largest |reference − signal| after ``start_s`` (a load step's dip)."""
    tr = ctx.run()
    after = tr["t"] >= start_s
    return float(np.max(np.abs(tr["reference"][after] - tr[signal][after])))


@metric("recovery_time_s", "run", "s", "Recovery time")
def recovery_time_s(ctx: Context, signal: str = "velocity", start_s: float = 0.0, band: float = 0.1) -> float:
    """Time after ``start_s`` until |reference − signal| stays within ``band``; NaN if never."""
    tr = ctx.run()
    after = tr["t"] >= start_s
    t, e = tr["t"][after], np.abs(tr["reference"][after] - tr[signal][after])
    outside = np.nonzero(e > band)[0]
    if len(outside) == 0:
        return 0.0
    if outside[-1] == len(t) - 1:
        return float("nan")
    return float(t[outside[-1] + 1] - start_s)


@metric("integrated_error", "run", "", "Integrated error")
def integrated_error(ctx: Context, signal: str = "velocity", start_s: float = 0.0) -> float:
    """∫(reference − signal) dt from ``start_s`` to the run's end, in the signal's unit × s (for a speed: the
    angle the shaft falls behind the reference, rad). A PI loop that rejects a load step of d volts ends
    with this equal to d/Ki: its integrator must make up the load."""
    tr = ctx.run()
    after = tr["t"] >= start_s
    dt = float(tr["t"][1] - tr["t"][0])
    return float(np.sum(tr["reference"][after] - tr[signal][after]) * dt)


@metric("rms", "run", "", "RMS")
def rms_of(ctx: Context, signal: str = "error", from_s: float = 0.0) -> float:
    tr = ctx.run()
    keep = tr["t"] >= from_s
    return M.rms(tr[signal][keep])


@metric("control_noise_rms_v", "run", "V", "Sample-to-sample change")
def control_noise_rms_v(ctx: Context, from_s: float = 0.0) -> float:
    """RMS of the control's sample-to-sample change, √mean((u[k] − u[k−1])²), after ``from_s``.

    What the sheet's words say ("the control's sample-to-sample change under 0.3 V rms"), and what a
    student computes from their recording's ``control`` column with one ``numpy.diff``. A settled loop's
    control moves slowly, so nearly all of it is the noise the loop passes from the sensor to the DAC (for
    white noise of σ it is σ√2).
    """
    tr = ctx.run()
    u = tr["control"][tr["t"] >= from_s]
    return float(np.sqrt(np.mean(np.diff(u) ** 2)))


@metric("answer", "answer", "", "Answer")
def answer_value(ctx: Context, field: str) -> float:
    """The submitted number in ``field``."""
    return float(ctx.answer[field])


@metric("answer_relative_error_pct", "answer", "%", "Error", distance=True)
def answer_relative_error_pct(ctx: Context, field: str, truth: str) -> float:
    """|answer − truth| / |truth| in percent: a tolerance that scales with the student's variant."""
    true = TRUTHS[truth](ctx)
    return abs(float(ctx.answer[field]) - true) / abs(true) * 100.0 if true else math.inf


def setting_truth(path: str) -> Callable[[Context], float]:
    """A truth that is a setting of the student's variant itself."""
    def truth_of(ctx: Context) -> float:
        return ctx.num(path)
    truth_of.__doc__ = f"The variant's setting `{path}`."  # what docs/lab-sheets.md says of it
    return truth_of


@metric("setting", "any", "", "Setting")
def setting_value(ctx: Context, path: str) -> float:
    """A number of the setup in force (a task may ask for the derivative to be on: Kd ≥ something)."""
    return ctx.num(path)
