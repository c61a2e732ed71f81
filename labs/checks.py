"""Comparing a measured number with what a check asks, and saying so in one sentence.

A :class:`CheckResult` is what the student reads: the value, what was asked,
the points, and feedback with the number in it ("Overshoot 23.4 % — at most
10 % asked"). A NaN (a step that never settles) fails with its own words.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from . import metrics as MX
from .sheet import Check


@dataclass(frozen=True)
class CheckResult:
    name: str
    metric: str
    value: float | None
    target: float | None
    low: float | None
    high: float | None
    unit: str
    points: float
    max_points: float
    passed: bool
    feedback: str
    scenario: str = ""
    #: A failed answer's known mistake, in words (:data:`labs.metrics.HINTS`): shown even where the verdict
    #: hides the numbers.
    hint: str = ""

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def bounds(check: Check, truth: float | None = None) -> tuple[float | None, float | None, float | None]:
    """(target, low, high) of the acceptable values; ``truth``: the check's truth, or its spec's drawn value."""
    given = check.truth is not None or check.spec is not None
    if check.at_most is not None:
        return None, None, truth if check.spec is not None else check.at_most
    if check.at_least is not None:
        return None, truth if check.spec is not None else check.at_least, None
    if check.band is not None:
        return None, check.band[0], check.band[1]
    target = truth if given else check.target
    assert target is not None and check.tolerance is not None
    tol = check.tolerance * abs(target) if check.relative else check.tolerance
    return target, target - tol, target + tol


def _num(x: float) -> str:
    """A measured number to three figures: what a student can compare with the spec at a glance."""
    return f"{x:.3g}"


def asked(check: Check, target: float | None, low: float | None, high: float | None) -> str:
    u = f" {check.unit}" if check.unit else ""
    if check.at_most is not None:
        return f"at most {high:g}{u} asked"
    if check.at_least is not None:
        return f"at least {low:g}{u} asked"
    if check.band is not None:
        return f"between {check.band[0]:g} and {check.band[1]:g}{u} asked"
    assert target is not None and check.tolerance is not None
    tol = f"{check.tolerance * 100:g} %" if check.relative else f"{_num(check.tolerance)}{u}"
    return f"{_num(target)}{u} ± {tol} asked"


def judge(check: Check, value: float, truth: float | None = None, scenario: str = "",
          share: float = 1.0) -> CheckResult:
    """The result of ``check`` for a measured ``value``; ``share`` of its points are at stake here."""
    target, low, high = bounds(check, truth)
    finite = math.isfinite(value)
    passed = finite and (low is None or value >= low) and (high is None or value <= high)
    max_points = check.points * share
    u = f" {check.unit}" if check.unit else ""
    where = f" ({scenario})" if scenario else ""
    if check.feedback:
        text = check.feedback.format(value=value, target=target if target is not None else math.nan,
                                     limit=high if high is not None else low if low is not None else math.nan,
                                     lo=low if low is not None else math.nan, hi=high if high is not None else math.nan,
                                     tolerance=check.tolerance or 0.0, unit=check.unit, scenario=scenario,
                                     label=check.label)
    elif finite:
        text = f"{check.label} {_num(value)}{u} — {asked(check, target, low, high)}{where}"
    else:
        text = f"{check.label}: never reached (the response did not get there) — " \
               f"{asked(check, target, low, high)}{where}"
    hint = ""
    if not passed and finite and truth is not None and check.truth in MX.HINTS:
        hint = MX.HINTS[check.truth](value, truth)
    if hint:
        text = f"{text}. {hint}"
    return CheckResult(check.name, check.metric, value if finite else None, target, low, high, check.unit,
                       max_points if passed else 0.0, max_points, passed, text, scenario, hint)
