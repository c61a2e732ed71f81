"""The format of a lab sheet's front matter, declared once: every key, its type, default and meaning.

Each mapping of the front matter is a :class:`~labs.schema_types.Model` — the sheet, a task, its
submission, its run and scenarios, a check, the audit thresholds — listing its keys and the rules
across them (:mod:`labs.schema_rules`). :mod:`labs.reader` walks :data:`SHEET` over a sheet's YAML
and builds the :mod:`labs.sheet` dataclasses from it; :mod:`labs.sheet_doc` prints it as
docs/lab-sheets.md. Adding a key is one :class:`~labs.schema_types.Key` here (and its dataclass field).
"""

from __future__ import annotations

import dataclasses
import math
import re
from datetime import datetime
from typing import Any

from . import code_budget as B
from . import metrics as MX
from . import schema_rules as R
from .schema_settings import Column, Randomisations, RigName, SettingPath, Settings
from .schema_types import (
    BAD,
    Flag,
    Key,
    ListOf,
    Model,
    Named,
    Number,
    OneKey,
    OneOf,
    Reading,
    Sub,
    Text,
    TextOrWhole,
    Type,
    Variant,
    is_number,
)
from .sheet import FEEDBACK, AnswerField, AuditThresholds, Check, RunSpec, Scenario, Spec, Task

SLUG = re.compile(r"^[a-z0-9][a-z0-9_-]{0,63}$")
FEEDBACK_MEANINGS = dict(zip(FEEDBACK, (
    "the grade, every check's verdict and feedback as soon as it is graded (a truth the student must find "
    "shows as a verdict only)",
    "the score only, never the checks",
    "nothing but that it was graded until the deadline; then as `immediately`"), strict=True))


SLUG_TEXT = Text(lambda s: bool(SLUG.match(s)), "must be lower-case letters, digits, '-' or '_' (a URL part)",
                 "lower-case letters, digits, `-`, `_` (≤ 64)")


class Deadline(Type):
    text = "ISO date-time with a time zone"

    def read(self, r: Reading, raw: Any, path: str) -> Any:
        try:
            value = raw if isinstance(raw, datetime) else datetime.fromisoformat(str(raw))
        except ValueError:
            r.issue(path, "must be an ISO date-time, e.g. 2027-01-31T23:59:00+00:00")
            return BAD
        if value.tzinfo is None:
            r.issue(path, "needs a time zone (…Z or +01:00): a deadline must mean one instant")
            return BAD
        return value


class Scalar(Type):
    """Text or a number, kept as its text (a choice answer's choices: ``[10, 12, 14]``)."""

    text = "text or number"

    def read(self, r: Reading, raw: Any, path: str) -> Any:
        if not (isinstance(raw, str) or is_number(raw)):
            r.issue(path, f"must be text or a number, got {raw!r}")
            return BAD
        return raw

    def build(self, value: Any) -> str:
        return str(value)


class Band(Type):
    text = "[lo, hi], two numbers with lo ≤ hi"

    def read(self, r: Reading, raw: Any, path: str) -> Any:
        if not (isinstance(raw, list) and len(raw) == 2 and all(is_number(v) for v in raw) and raw[0] <= raw[1]):
            r.issue(path, "must be [lo, hi] with lo ≤ hi")
            return BAD
        return raw

    def build(self, value: Any) -> tuple[float, float]:
        return float(value[0]), float(value[1])


def _spec_ref(r: Reading, raw: Any, path: str) -> str | None:
    """The spec named by ``{spec: NAME}`` (the task's rule checks it exists), None if ``raw`` is not that form."""
    if isinstance(raw, dict) and set(raw) == {"spec"}:
        if not isinstance(raw["spec"], str):
            r.issue(path, f"a spec is named by text, got {raw['spec']!r}")
            return BAD
        return str(raw["spec"])
    return None


class Limit(Type):
    """A number, or ``{spec: NAME}``: the student's own drawn value of the task's spec. Fills the comparison
    (``at_most``, ``at_least``) and ``spec``."""

    def __init__(self, field: str):
        self.field = field
        self.text = "a number, or `{spec: NAME}` (one of the task's specs)"

    def read(self, r: Reading, raw: Any, path: str) -> Any:
        spec = _spec_ref(r, raw, path)
        if spec is BAD:
            return BAD
        if spec is not None:
            return {self.field: math.nan, "spec": spec}
        if is_number(raw):
            return {self.field: float(raw)}
        r.issue(path, "must be a number or {spec: NAME}")
        return BAD


class Target(Type):
    """A number, ``{truth: NAME}`` (a registered truth of the student's variant) or ``{spec: NAME}`` (the
    task's spec as the student drew it). Fills ``target``, ``truth`` or ``spec``."""

    text = "a number, `{truth: NAME}` (a registered truth) or `{spec: NAME}` (one of the task's specs)"

    def read(self, r: Reading, raw: Any, path: str) -> Any:
        if isinstance(raw, dict) and set(raw) == {"truth"}:
            if raw["truth"] not in MX.TRUTHS:
                r.issue(path, f"unknown truth {raw['truth']!r}; known: {', '.join(sorted(MX.TRUTHS))}")
                return BAD
            return {"truth": raw["truth"]}
        spec = _spec_ref(r, raw, path)
        if spec is BAD:
            return BAD
        if spec is not None:
            return {"target": math.nan, "spec": spec}
        if is_number(raw):
            return {"target": float(raw)}
        r.issue(path, "must be a number, {truth: NAME} or {spec: NAME}")
        return BAD


class Tolerance(Type):
    """A number ≥ 0 (in the metric's unit) or a percentage of the target (``5%``). Fills ``tolerance``, ``relative``."""

    text = "a number ≥ 0, or a percentage like `5%`"

    def read(self, r: Reading, raw: Any, path: str) -> Any:
        if isinstance(raw, str) and raw.strip().endswith("%"):
            try:
                return {"tolerance": float(raw.strip()[:-1]) / 100.0, "relative": True}
            except ValueError:
                pass
        elif is_number(raw) and raw >= 0:
            return {"tolerance": float(raw)}
        r.issue(path, "must be a number, or a percentage like '5%'")
        return BAD


class MetricName(Type):
    text = "a registered metric (below)"

    def read(self, r: Reading, raw: Any, path: str) -> Any:
        if not isinstance(raw, str):
            r.issue(path, f"must be text, got {raw!r}")
            return BAD
        if raw not in MX.METRICS:
            r.issue(path, f"unknown metric {raw!r}; known: {', '.join(sorted(MX.METRICS))}")
            return BAD
        return raw


FRACTION = Number(0, 1, why="must be a fraction in [0, 1]")
AUDIT = Model("audit", "What `dynolab lab audit` holds each task to (it warns past them).", (
    Key("guess_max", FRACTION, "The most a blind guesser's chance to pass within the attempts allowed may be.",
        default=0.05),
    Key("copy_max", FRACTION, "The most the chance that another student's correct answer passes may be.",
        default=0.05),
    Key("reference_min", FRACTION, "The least share of variants on which the reference answer gets full marks.",
        default=1.0),
    Key("honest_min", FRACTION, "The least share of variants on which a simulated honest student gets full "
                                "marks.", default=0.99),
), make=AuditThresholds)
#: A task's own thresholds: the keys it leaves out are the sheet's.
TASK_AUDIT = Model("task audit", "A task's own audit thresholds; a key left out is the sheet's `audit`.",
                   tuple(Key(k.name, k.type, k.doc, default=k.default, default_text="the sheet's")
                         for k in AUDIT.keys),
                   make=AuditThresholds, inherit="audit")


def _check(metric: str, unit: str | None, label: str | None, args: dict[str, Any], **fields: Any) -> Check:
    m = MX.METRICS[metric]
    if fields.get("target") is None and "truth" not in fields:  # a tolerance beside a limit or band means nothing
        fields.pop("tolerance", None), fields.pop("relative", None)
    return Check(metric=metric, unit=m.unit if unit is None else unit, label=m.label if label is None else label,
                 args=tuple(sorted(args.items())), **fields)


CHECK = Model("check", "One graded comparison: a registered metric, measured, against a limit, a band or a target.", (
    Key("name", Text(), "The check's name in the grade.", required=True),
    Key("metric", MetricName(), "What is measured: a registered metric.", required=True),
    Key("args", Named(Type()), "The metric's keyword arguments (its signature, below).", default={}),
    Key("points", Number(0, why="must be ≥ 0"), "What passing it is worth.", required=True),
    Key("at_most", Limit("at_most"), "Pass if the value is at most this.", field="*"),
    Key("at_least", Limit("at_least"), "Pass if the value is at least this.", field="*"),
    Key("band", Band(), "Pass if the value is within [lo, hi]."),
    Key("target", Target(), "Pass if the value is within `tolerance` of this.", field="*"),
    Key("tolerance", Tolerance(), "A target's tolerance.", field="*"),
    Key("unit", Text(), "The value's unit in the feedback.", default_text="the metric's"),
    Key("label", Text(), "The value's name in the feedback.", default_text="the metric's"),
    Key("feedback", Text(), "A sentence template: `{value}`, `{target}`, `{limit}`, `{lo}`, `{hi}`, `{tolerance}`, "
                            "`{unit}`, `{scenario}`, `{label}`.", default=""),
    Key("scenarios", ListOf(Text()), "The scenarios it applies to; all if left out.", default=[]),
), rules=(R.one_comparison, R.metric_args_bound, R.feedback_formats), make=_check)

FIELD = Model("answer field", "One number or choice the student types in, by its name.", (
    Key("type", OneOf({"number": "a number", "integer": "a whole number", "choice": "one of `choices`"}),
        "What the student types.", default="number"),
    Key("unit", Text(), "The unit the answer is in (the form shows it; a `{value, unit}` answer must match).",
        default=""),
    Key("label", Text(), "The form's label.", default_text="the field's name"),
    Key("choices", ListOf(Scalar()), "A choice field's choices.", default=[]),
), rules=(R.choices_listed,))


def _answer_fields(fields: dict[str, dict[str, Any]]) -> dict[str, Any]:
    return {"fields": tuple(AnswerField(name, f["type"], f["unit"], f["label"] if f["label"] is not None else name,
                                        f["choices"]) for name, f in fields.items())}


SETUP = Model("setup submission", "The student submits settings, under the prefixes allowed.", (
    Key("allowed", ListOf(Text(), 1, "list the setting prefixes the student may set"),
        "Setting prefixes the student may set (`controller.pid`); the lab's fixes, randomised settings, the run's "
        "base and scenario changes excepted.", required=True, missing="list the setting prefixes the student "
                                                                      "may set"),
), rules=(R.prefixes_name_settings,))
RECORDING = Model("recording submission", "The student submits a window of one of their own recordings.", (
    Key("columns", ListOf(Column()), "Columns the recording must have.", default=["t"]),
    Key("min_duration_s", Number(0, why="must be a number of seconds ≥ 0"), "The window's shortest length, s.",
        default=0.0),
))
CODE = Model("code submission", "The student submits a Python controller, run in the sandbox. Its time is "
                                 "budgeted from a reference controller timed on the task's own scenarios: "
                                 f"`step()` may take {B.ANSWER_PER_REFERENCE:g}× the reference's time "
                                 f"answering (at least {B.ANSWER_FLOOR_S:g} s in all), the run "
                                 f"{B.WALL_PER_REFERENCE:g}× its wall clock (at least {B.WALL_FLOOR_S:g} s); "
                                 "a `step()` that sleeps or waits is stopped there with a timeout. A code task "
                                 f"without a `cooldown_s` gets {B.CODE_COOLDOWN_S:g} s: one student's code does "
                                 "not hold the grading worker the class shares.", (
    Key("params", ListOf(Text(), why="list the setting paths the code's reset(params) receives"),
        "Settings `reset(params)` receives besides the sample period and the limits (never a load).", default=[]),
), rules=(R.code_params_handed,))
SUBMIT = OneKey({
    "answer": Variant(Named(Sub(FIELD), 1, "an answer needs at least one field", build=_answer_fields),
                      "Typed answer fields, by name."),
    "setup": Variant(Sub(SETUP), "Settings, run as the task's `run` says."),
    "recording": Variant(Sub(RECORDING), "A window of a recording."),
    "code": Variant(Sub(CODE), "A controller's source."),
}, "must name one of answer, setup, recording or code", "must be answer, setup, recording or code",
    build=lambda kind, fields: {"kind": kind, **fields})

SCENARIO = Model("scenario", "One run of a submitted setup or code.", (
    Key("name", Text(), "Its name (checks name it in `scenarios`).", required=True),
    Key("changes", Settings(), "Settings it changes over the run's base.", default={}),
    Key("seed", Number(0, whole=True, why="must be a whole number ≥ 0"), "The noise seed.",
        default_text="its index in the list"),
    Key("hidden", Flag(), "Hidden from the student (never named in what they read).", default=False),
))
PLOT = Model("plot", "What the grade plots.", (
    Key("signal", Column(), "The column plotted.", default=""),
    Key("from_s", Number(0), "Plotted from this time, s.", default=0.0),
))


def _run(duration_s: float, base: Any, scenarios: tuple[dict[str, Any], ...], baseline: Any,
         plot: dict[str, Any] | None) -> RunSpec:
    scs = tuple(Scenario(s["name"], s["changes"], i if s["seed"] is None else s["seed"], s["hidden"])
                for i, s in enumerate(scenarios))
    plot = plot or {"signal": "", "from_s": 0.0}
    return RunSpec(duration_s, base, scs, baseline, plot["signal"], plot["from_s"])


RUN = Model("run", "How a setup or code task's submission is run.", (
    Key("duration_s", Number(0, 600, open_low=True, why="must be a number of seconds in (0, 600]"),
        "Each run's length, s.", required=True, missing="must be a number of seconds in (0, 600]"),
    Key("base", Settings(), "Settings every scenario starts from, over the lab's fixes and the student's setup.",
        default={}),
    Key("scenarios", ListOf(Sub(SCENARIO), 1, "list at least one scenario"), "The runs, visible and hidden.",
        required=True, missing="list at least one scenario"),
    Key("baseline", Settings(), "Changes that make the comparison run beside each scenario (e.g. the scheme off).",
        default={}),
    Key("plot", Sub(PLOT), "What the grade plots.", default=None),
), rules=(R.scenarios_build, R.one_visible_scenario), make=_run)


def _specs(specs: dict[str, dict[str, Any]]) -> tuple[Spec, ...]:
    out = []
    for name, f in specs.items():
        low, high = f["range"] or (0.0, 0.0)
        out.append(Spec(name, low=low, high=high, choices=tuple(float(c) for c in f["choices"]), unit=f["unit"],
                        label=f["label"] if f["label"] is not None else name, setting=f["setting"] or "",
                        digits=f["digits"]))
    return tuple(out)


SPEC = Model("spec", "One number of the task's specification, drawn per student and shown on their task: their "
                     "own target (an overshoot, a time constant, a reference's period). Checks compare with it "
                     "by `{spec: NAME}`.", (
    Key("range", Band(), "Drawn uniformly from [lo, hi].", default_text="none"),
    Key("choices", ListOf(Number()), "Or drawn from these numbers.", default=[]),
    Key("unit", Text(), "Its unit, as the student reads it.", default=""),
    Key("label", Text(), "What the student reads it as.", default_text="the spec's name"),
    Key("setting", SettingPath(), "A setting of the rig the drawn value also sets in every run of the task "
                                  "(over the run's base; the student sets it on their bench).",
        default_text="none"),
    Key("digits", Number(1, 6, whole=True), "Significant digits the drawn value keeps.", default=3),
), rules=(R.one_draw, R.spec_fits_its_setting))

def _task(**fields: Any) -> Task:
    """A task; a check against a spec and without a unit of its own (an answer's) says the spec's; a code task
    without a cooldown gets :data:`.code_budget.CODE_COOLDOWN_S`."""
    if fields.get("cooldown_s") is None:
        fields["cooldown_s"] = B.CODE_COOLDOWN_S if fields.get("kind") == "code" else 0.0
    units = {s.name: s.unit for s in fields.get("specs") or ()}
    fields["checks"] = tuple(dataclasses.replace(c, unit=units[c.spec]) if c.spec in units and not c.unit else c
                             for c in fields["checks"])
    return Task(**fields)


TASK = Model("task", "One graded part of the lab.", (
    Key("id", SLUG_TEXT, "The task's id, a URL part.", required=True),
    Key("title", Text(), "Its title.", required=True),
    Key("points", Number(0, open_low=True, why="must be positive"), "What it is worth; the checks' points add "
                                                                    "up to it.", required=True),
    Key("submit", SUBMIT, "What the student submits: exactly one form.", required=True,
        missing="must name one of answer, setup, recording or code", field="*"),
    Key("run", Sub(RUN), "How a setup or code submission is run."),
    Key("checks", ListOf(Sub(CHECK), 1, "a task needs a list of at least one check"), "What is graded.",
        required=True, missing="a task needs a list of at least one check"),
    Key("attempts", Number(1, whole=True, why="must be a whole number ≥ 1 (leave it out for no limit)"),
        "Attempts allowed.", default_text="no limit"),
    Key("cooldown_s", Number(0, why="must be a number of seconds ≥ 0"), "Seconds between attempts.",
        default_text=f"0; {B.CODE_COOLDOWN_S:g} for a code task"),
    Key("deadline", Deadline(), "When submissions close (and `after_deadline` feedback opens).",
        default_text="none"),
    Key("feedback", OneOf(FEEDBACK_MEANINGS), "What the student reads of a grade, and when.", default="immediately"),
    Key("audit", Sub(TASK_AUDIT), "This task's own audit thresholds.", default_text="the sheet's"),
    Key("specs", Named(Sub(SPEC), build=_specs), "Its specification's numbers, each student's own (shown to them).",
        default={}, default_text="none"),
), rules=(R.runs_for_setups_and_code, R.check_names_differ, R.metrics_fit_the_submission, R.check_scenarios_exist,
          R.checks_add_up, R.check_specs_exist), make=_task)

SHEET = Model("sheet", "The front matter: what the lab fixes, varies and grades.", (
    Key("id", SLUG_TEXT, "The lab's id, a URL part.", required=True),
    Key("title", Text(), "Its title.", required=True),
    Key("version", TextOrWhole(), "Its version, as text.", required=True),
    Key("rig", RigName(), "The rig it runs on; every setting named below is this rig's.", required=True),
    Key("seed", Number(whole=True), "The seed of offline variants (tests, `dynolab lab grade`).", required=True),
    Key("fixes", Settings(), "Settings every student's bench has.", default={}),
    Key("randomise", Randomisations(), "Settings each student's variant draws: from a range, ± a fraction of the "
                                       "default, or a list.", default=[], default_text="none"),
    Key("audit", Sub(AUDIT), "The audit thresholds of every task.", default_text="the defaults below"),
    Key("tasks", ListOf(Sub(TASK), 1, "a lab needs a list of at least one task"), "The graded tasks.",
        required=True, missing="a lab needs a list of at least one task"),
), rules=(R.fixes_hold_together, R.fixed_or_randomised, R.task_ids_differ))
