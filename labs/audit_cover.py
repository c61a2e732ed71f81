"""The best a blind guesser can do on an answer task, computed from the variants' truths.

Each check of an answer task that compares one field with a truth (``answer`` against a target ± a
tolerance or inside limits, ``answer_relative_error_pct`` at most p %) accepts, on each variant, an
interval of that field. A guesser who knows the sheet (the spread of the variants and the tolerances)
but not their variant picks, per field, the k values that hit the most variants' intervals: with
per-check verdicts each field is searched on its own (a passed field is kept), so the task passes when
every field's k values cover its variant; without them (only a score that cannot be decoded, or nothing
before the deadline) one submission must pass every check at once, so the k guesses are whole answers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import combinations

import numpy as np

from . import metrics as MX
from .checks import bounds
from .sheet import Check, Task


@dataclass(frozen=True)
class FieldIntervals:
    """Per variant, the values of one answer field that pass every check on it: ``lo[v] ≤ x ≤ hi[v]``."""

    field: str
    lo: np.ndarray
    hi: np.ndarray
    checks: tuple[str, ...]


def check_interval(check: Check, ctx: MX.Context) -> tuple[str, float, float] | None:
    """(field, low, high) that ``check`` accepts on the variant of ``ctx``; None if it is not that simple."""
    args = dict(check.args)
    field = args.get("field")
    if not isinstance(field, str):
        return None
    if check.metric == "answer":
        truth = float(MX.TRUTHS[check.truth](ctx)) if check.truth else \
            float(ctx.specs[check.spec]) if check.spec is not None else None
        _, low, high = bounds(check, truth)
        return field, -math.inf if low is None else low, math.inf if high is None else high
    if check.metric == "answer_relative_error_pct" and check.at_most is not None and check.at_least is None:
        true = float(MX.TRUTHS[args["truth"]](ctx))
        half = abs(true) * (ctx.specs[check.spec] if check.spec is not None else check.at_most) / 100.0
        return field, true - half, true + half
    return None


def field_intervals(task: Task, setups: Sequence[MX.Context]) -> list[FieldIntervals] | None:
    """Every field's accepted interval on each variant, or None if a check is not an interval of one field."""
    by_field: dict[str, tuple[np.ndarray, np.ndarray, list[str]]] = {}
    n = len(setups)
    for check in task.checks:
        rows = [check_interval(check, ctx) for ctx in setups]
        if any(r is None for r in rows):
            return None
        field = rows[0][0]  # type: ignore[index]
        lo = np.array([r[1] for r in rows])  # type: ignore[index]
        hi = np.array([r[2] for r in rows])  # type: ignore[index]
        old_lo, old_hi, names = by_field.get(field, (np.full(n, -math.inf), np.full(n, math.inf), []))
        by_field[field] = (np.maximum(old_lo, lo), np.minimum(old_hi, hi), [*names, check.name])
    if any(f.type == "choice" for f in task.fields):
        return None
    return [FieldIntervals(f, lo, hi, tuple(names)) for f, (lo, hi, names) in by_field.items()]


def best_points(lo: np.ndarray, hi: np.ndarray, k: int) -> list[float]:
    """The ``k`` values that fall inside the most of the intervals ``[lo, hi]`` (exact, by dynamic programming).

    Some best set has every point at an interval's right end (slide a point right until it would leave an
    interval it is in). With candidates c sorted, adding c_i after c_j (j < i) gains the intervals that hold
    c_i but start after c_j — those holding both hold everything between, so they were counted already.
    """
    ok = lo <= hi
    lo, hi = lo[ok], hi[ok]
    if len(lo) == 0:
        return []
    c = np.unique(hi)
    holds = (lo[None, :] <= c[:, None]) & (c[:, None] <= hi[None, :])  # (candidate, interval)
    after = lo[None, :] > c[:, None]  # (previous candidate, interval): starts after it
    gain = np.einsum("ij,kj->ki", holds, after.astype(np.int64), optimize=True)  # gain[prev, i]
    first = holds.sum(axis=1)
    m = len(c)
    used = min(k, m)
    best = first.astype(np.int64)
    back = np.full((used, m), -1)
    for j in range(1, used):
        allowed = np.where(np.tri(m, k=-1, dtype=bool).T, best[:, None] + gain, -1)  # prev < i only
        prev = np.argmax(allowed, axis=0)
        cand = allowed[prev, np.arange(m)]
        improve = cand > best
        back[j] = np.where(improve, prev, -1)
        best = np.where(improve, cand, best)
    i = int(np.argmax(best))
    chosen = [i]
    for j in range(used - 1, 0, -1):
        if back[j, i] < 0:
            continue
        i = int(back[j, i])
        chosen.append(i)
    # Each point to the middle of where it still holds the same intervals: a right end fits the sampled
    # variants but sits on the edge of the next student's interval.
    points = [float((lo[holds[i]].max() + hi[holds[i]].min()) / 2) for i in chosen]
    return _fill(sorted(points), k, float(lo.min()), float(hi.max()))


def _fill(points: list[float], k: int, low: float, high: float) -> list[float]:
    """Attempts left once every sampled variant is covered go to the widest gaps: a variant the sample
    missed lies between the points, and a guesser with attempts to spare sweeps there."""
    edges = [low, *points, high]
    while len(points) < k:
        gaps = np.diff(edges)
        g = int(np.argmax(gaps))
        edges.insert(g + 1, (edges[g] + edges[g + 1]) / 2)
        points = edges[1:-1]
    return points


def covered(lo: np.ndarray, hi: np.ndarray, points: Sequence[float]) -> np.ndarray:
    """Per variant: some point lies in its interval."""
    if not points:
        return np.zeros(len(lo), dtype=bool)
    p = np.asarray(points)
    return np.asarray(((lo[:, None] <= p[None, :]) & (p[None, :] <= hi[:, None])).any(axis=1))


def per_check_verdicts_known(task: Task, feedback_checks: bool) -> bool:
    """Whether a graded attempt tells which checks passed: shown outright, or decodable from the score alone."""
    if task.feedback == "after_deadline":
        return False
    if feedback_checks:
        return True
    sums = [sum(c.points for c in subset) for r in range(len(task.checks) + 1)
            for subset in combinations(task.checks, r)]
    return len({round(s, 9) for s in sums}) == len(sums)


def joint_guesses(fields: Sequence[FieldIntervals], k: int) -> list[dict[str, float]]:
    """Greedily, ``k`` whole answers that pass every check on the most variants (each variant's centre a candidate).

    Greedy maximum coverage gets at least 1 − 1/e of the best; it is exact when one field is asked.
    """
    mids = np.stack([np.where(np.isfinite(f.lo) & np.isfinite(f.hi), (f.lo + f.hi) / 2,
                              np.where(np.isfinite(f.lo), f.lo, f.hi)) for f in fields], axis=1)  # (cand, field)
    passes = np.ones((len(mids), len(mids)), dtype=bool)  # (candidate, variant)
    for j, f in enumerate(fields):
        passes &= (f.lo[None, :] <= mids[:, j, None]) & (mids[:, j, None] <= f.hi[None, :])
    left = np.ones(len(mids), dtype=bool)
    chosen: list[dict[str, float]] = []
    for _ in range(min(k, len(mids))):
        gain = (passes & left[None, :]).sum(axis=1)
        i = int(np.argmax(gain))
        if gain[i] == 0:
            break
        chosen.append({f.field: float(mids[i, j]) for j, f in enumerate(fields)})
        left &= ~passes[i]
    return chosen


def joint_passes(fields: Sequence[FieldIntervals], guesses: Sequence[dict[str, float]]) -> np.ndarray:
    n = len(fields[0].lo)
    hit = np.zeros(n, dtype=bool)
    for g in guesses:
        one = np.ones(n, dtype=bool)
        for f in fields:
            one &= (f.lo <= g[f.field]) & (g[f.field] <= f.hi)
        hit |= one
    return hit
