"""The grading engine: one submission in, one grade document out (PrairieLearn-like).

``grade`` follows a fixed lifecycle — parse (format errors, no attempt
spent), build the student's variant, run or read what is to be measured,
judge each check, assemble the document. The document carries a 0–1 score,
points, every check's result with its feedback sentence, the data to plot a
run against its specification's envelope, and the provenance that makes a
regrade comparable: the sheet's id, version and hash, the variant, the
seeds and the code version. Nothing in it depends on the clock, so grading
the same submission twice gives the same document.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import sandbox
from sim.errors import SettingError
from sim.settings import nest

from . import metrics as MX
from .checks import CheckResult, judge
from .errors import GraderError, SubmissionFormatError
from .feedback import keeps_secret, visible
from .provenance import code_version
from .runs import ScenarioRun, run_scenarios, scenario_setups
from .sheet import Check, LabSheet, Task
from .submissions import Recording, parse_answer, parse_code, parse_setup, parse_window
from .variants import VariantSource, draw_variant, offline_source, task_specs, variant_seed, variant_setup

__all__ = ["Grade", "Plot", "grade", "keeps_secret", "submission_schema", "visible"]

#: Points per plotted series: enough for a step response, small enough for a JSON grade.
PLOT_POINTS = 400


@dataclass(frozen=True)
class Plot:
    scenario: str
    hidden: bool
    t: list[float]
    series: dict[str, list[float]]
    envelope: dict[str, list[float]] = field(default_factory=dict)
    #: The control voltage u (V) over the same times, when the rig records one: a run that missed its
    #: envelope because the amplifier saturated shows it flat at the limit.
    control: list[float] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        # Not dataclasses.asdict: it deep-copies every float of the series one by one, a third of a
        # queued grade's time; these lists are made for this document and shared with nothing.
        return {"scenario": self.scenario, "hidden": self.hidden, "t": self.t, "series": dict(self.series),
                "envelope": dict(self.envelope), "control": self.control}


@dataclass(frozen=True)
class Grade:
    lab: str
    task: str
    student: str
    score: float
    points: float
    max_points: float
    checks: list[CheckResult]
    plots: list[Plot]
    provenance: dict[str, Any]
    #: Code tasks: what the student's code printed (capped), and why it stopped if it did.
    output: str = ""
    fault: dict[str, Any] | None = None

    def to_json(self) -> dict[str, Any]:
        return {"lab": self.lab, "task": self.task, "student": self.student, "score": self.score,
                "points": self.points, "max_points": self.max_points,
                "checks": [c.to_json() for c in self.checks], "plots": [p.to_json() for p in self.plots],
                "provenance": copy.deepcopy(self.provenance), "output": self.output,
                "fault": copy.deepcopy(self.fault)}


def _args(check: Check) -> dict[str, Any]:
    return dict(check.args)


def _measure(check: Check, ctx: MX.Context) -> tuple[float, float | None]:
    """(value, truth) of one check; a failure here is ours, never the student's."""
    try:
        value = float(MX.METRICS[check.metric].fn(ctx, **_args(check)))
        truth = float(MX.TRUTHS[check.truth](ctx)) if check.truth else \
            float(ctx.specs[check.spec]) if check.spec is not None else None
    except SubmissionFormatError:
        raise
    except Exception as exc:
        raise GraderError(f"check {check.name} ({check.metric}) failed: {exc!r}") from exc
    return value, truth


def _grade_runs(task: Task, runs: list[ScenarioRun], specs: Mapping[str, float]) -> list[CheckResult]:
    results = []
    for check in task.checks:
        chosen = [r for r in runs if not check.scenarios or r.scenario.name in check.scenarios]
        for r in chosen:
            ctx = MX.Context(r.setup, r.trace, r.baseline, scenario=r.scenario.name, specs=specs)
            value, truth = _measure(check, ctx)
            label = r.scenario.name + (" — hidden" if r.scenario.hidden else "") if len(chosen) > 1 else ""
            results.append(judge(check, value, truth, label, share=1.0 / len(chosen)))
    return results


def _downsample(x: np.ndarray, stride: int) -> list[float]:
    return [float(v) if math.isfinite(v) else None for v in x[::stride]]  # type: ignore[misc]


def _limit(check: Check, specs: Mapping[str, float]) -> float:
    """An ``at_most`` check's limit: its number, or its spec as the student drew it."""
    assert check.at_most is not None
    return float(specs[check.spec]) if check.spec is not None else check.at_most


def _envelope(task: Task, t: np.ndarray, ref: np.ndarray, specs: Mapping[str, float]) -> dict[str, np.ndarray]:
    """Upper and lower bounds a step response must keep to, from the task's overshoot and settling checks."""
    over = next((c for c in task.checks if c.metric == "overshoot_pct" and c.at_most is not None), None)
    settle = next((c for c in task.checks if c.metric == "settling_time_s" and c.at_most is not None), None)
    if over is None and settle is None:
        return {}
    args = dict((over or settle).args)  # type: ignore[union-attr]
    start = float(args.get("start_s", 0.0))
    before = t < start
    initial = float(ref[before][-1]) if before.any() else 0.0
    final = float(ref[-1])
    span = final - initial
    os = (_limit(over, specs) if over else 100.0) / 100.0
    band = float(dict(settle.args).get("band_pct", 2.0)) / 100.0 if settle else os
    t_settle = start + (_limit(settle, specs) if settle else 0.0)
    upper = np.where(t < start, np.nan, np.where(t < t_settle, final + os * span, final + band * abs(span)))
    lower = np.where(t < t_settle, np.nan, final - band * abs(span))
    return {"upper": upper, "lower": lower}


def _plots(task: Task, runs: list[ScenarioRun], specs: Mapping[str, float]) -> list[Plot]:
    assert task.run is not None
    signal = task.run.plot_signal
    if not signal:
        return []
    plots = []
    for r in runs:
        t = r.trace["t"]
        keep = t >= task.run.plot_from_s
        t = t[keep]
        stride = max(1, len(t) // PLOT_POINTS)
        series = {signal: r.trace[signal][keep]}
        if "reference" in r.trace:
            series["reference"] = r.trace["reference"][keep]
        if r.baseline is not None:
            series[f"{signal} (baseline)"] = r.baseline[signal][keep]
        env = _envelope(task, t, series["reference"], specs) if "reference" in series else {}
        control = _downsample(r.trace["control"][keep], stride) if "control" in r.trace and signal != "control" else []
        plots.append(Plot(r.scenario.name, r.scenario.hidden, _downsample(t, stride),
                          {k: _downsample(v, stride) for k, v in series.items()},
                          {k: _downsample(v, stride) for k, v in env.items()}, control))
    return plots


def grade(sheet: LabSheet, task_id: str, student: str, answer: Any, recording: Recording | None = None, *,
          variant_source: VariantSource | None = None) -> Grade:
    """Grade one submission of ``student`` to task ``task_id``.

    ``variant_source``: where the student's variant comes from (the server passes its keyed source);
    None: the sheet's committed seed, for offline work and tests.

    Raises :class:`SubmissionFormatError` for a malformed answer (not graded,
    no attempt spent) and :class:`GraderError` for our own failure.
    """
    try:
        task = sheet.task(task_id)
    except KeyError:
        raise SubmissionFormatError("task", f"{sheet.id} has no task {task_id!r}; it has "
                                            f"{', '.join(t.id for t in sheet.tasks)}") from None
    source = variant_source or offline_source(sheet)
    variant = variant_setup(sheet, student, source)
    specs = task_specs(sheet, task, student, source)
    noise_seed = variant_seed(sheet, student, "", source)
    plots: list[Plot] = []
    # The source is described, never its per-path seeds: with one of those, public code redraws the value.
    seeds: dict[str, Any] = {"source": source.describe()}
    output, fault = "", None
    if task.kind == "answer":
        parsed = parse_answer(task, answer)
        ctx = MX.Context(variant, answer=parsed, specs=specs)
        results = [judge(c, *_measure(c, ctx)) for c in task.checks]
    elif task.kind == "setup":
        setup = parse_setup(sheet, task, answer, variant)
        try:
            setups = scenario_setups(sheet, task, setup, specs)
            runs = run_scenarios(sheet, task, setups, noise_seed)
        except SettingError as exc:
            raise SubmissionFormatError(f"setup.{exc.path}", exc.reason) from None
        results = _grade_runs(task, runs, specs)
        plots = _plots(task, runs, specs)
        assert task.run is not None
        seeds["noise"] = [noise_seed, *(s.seed for s in task.run.scenarios)]
    elif task.kind == "code":
        results, plots, output, fault = _grade_code(sheet, task, parse_code(task, answer), variant, specs,
                                                    noise_seed)
        assert task.run is not None
        seeds["noise"] = [noise_seed, *(s.seed for s in task.run.scenarios)]
    else:
        window = parse_window(sheet, task, answer, recording, variant)
        ctx = MX.Context(variant, window, specs=specs)
        results = [judge(c, *_measure(c, ctx)) for c in task.checks]
    points = sum(r.points for r in results)
    max_points = sum(r.max_points for r in results)
    if not math.isclose(max_points, task.points, rel_tol=1e-9):
        raise GraderError(f"{sheet.id}/{task.id}: checks worth {max_points}, task worth {task.points}")
    provenance = {"sheet": sheet.id, "version": sheet.version, "sheet_sha256": sheet.sha256,
                  "variant": nest(draw_variant(sheet, student, source)), "specs": specs, "seeds": seeds,
                  "code_version": code_version()}
    return Grade(sheet.id, task.id, student, round(points / max_points, 12), round(points, 12), max_points, results,
                 plots, provenance, output, fault)


def _grade_code(sheet: LabSheet, task: Task, code: str, variant: Mapping[str, Any], specs: Mapping[str, float],
                noise_seed: int) -> tuple[list[CheckResult], list[Plot], str, dict[str, Any] | None]:
    """Run the student's code on every scenario and judge it as the tuned task is judged.

    Code that never ran a step (a syntax error, no ``Controller`` class) is a format error: no attempt
    spent. Code that fails while running (an exception, a timeout, a NaN) is graded: every check fails
    with the reason, since the run it should have produced does not exist.
    """
    from .code_budget import code_limits
    from .code_runs import run_code

    setups = scenario_setups(sheet, task, variant, specs)
    try:
        limits = code_limits(sheet, task, setups, noise_seed)  # outside the student's try: a failure is ours
    except sandbox.SandboxUnavailable as exc:
        raise GraderError(str(exc)) from exc
    try:
        runs, output = run_code(sheet, task, code, setups, noise_seed, limits=limits)
    except sandbox.ControllerFault as fault:
        if fault.before_running:
            raise SubmissionFormatError("code", fault.report()) from None
        doc = {"kind": fault.kind, "message": fault.message, "line": fault.line, "traceback": fault.traceback}
        said = f"Your controller stopped: {fault.message}"
        results = [CheckResult(c.name, c.metric, None, None, None, None, c.unit, 0.0, c.points, False, said)
                   for c in task.checks]
        return results, [], fault.output, doc
    except sandbox.SandboxUnavailable as exc:
        raise GraderError(str(exc)) from exc
    return _grade_runs(task, runs, specs), _plots(task, runs, specs), output, None


def submission_schema(sheet: LabSheet, task_id: str) -> dict[str, Any]:
    """The JSON Schema of what task ``task_id`` accepts: the form the page builds, the API's 422 rules."""
    from .schema_json import task_schema

    return task_schema(sheet, sheet.task(task_id))
