"""The rules of a lab sheet that tie several keys together, each a small named function the model lists.

A rule gets the reading, the values of one mapping as read (:data:`~labs.schema_types.BAD` where a
value broke its own type's rule: the rule then skips what it cannot judge) and the mapping's path,
and records an issue at the line of the value at fault. Its docstring is what the reference
(docs/lab-sheets.md) says of it.
"""

from __future__ import annotations

from typing import Any

from sim.errors import SettingError

from . import metrics as MX
from .schema_settings import whole
from .schema_types import BAD, Reading, ok
from .sheet import allows
from .yamlmarks import join

#: Rigs a code task can run on: those with a stepper that keeps the plant in the grader (sim.rigs.fractional.stepwise).
CODE_RIGS = ("fractional",)
#: Settings never handed to a student's code: the loads are the disturbances a hidden scenario varies.
SECRET_PREFIXES = ("load.",)
COMPARISONS = ("at_most", "at_least", "band", "target")


def _kind(task: dict[str, Any]) -> str | None:
    """What a task submits (``answer``, ``setup``, ``recording``, ``code``), None if its ``submit`` is bad."""
    submit = task.get("submit")
    return submit[0] if ok(submit) and submit is not None else None


def _checks(task: dict[str, Any]) -> list[tuple[int, dict[str, Any]]]:
    checks = task.get("checks")
    return [(i, c) for i, c in enumerate(checks) if ok(c)] if ok(checks) and checks else []


def fixes_hold_together(r: Reading, v: dict[str, Any], path: str) -> None:
    """The fixes, over the rig's defaults, build a rig: the settings' cross-checks hold."""
    if r.rig is not None and ok(v["fixes"]):
        whole(r, v["fixes"], "fixes")


def fixed_or_randomised(r: Reading, v: dict[str, Any], path: str) -> None:
    """A setting is either fixed or randomised, never both."""
    if ok(v["fixes"], v["randomise"]):
        for rand in v["randomise"]:
            if rand.path in v["fixes"]:
                r.issue(join("randomise", rand.path), "is also fixed; a setting is either fixed or randomised")


def task_ids_differ(r: Reading, v: dict[str, Any], path: str) -> None:
    """Task ids differ (each is a URL part)."""
    seen: set[str] = set()
    for i, task in enumerate(v["tasks"] if ok(v["tasks"]) else ()):
        tid = task.get("id") if ok(task) else BAD
        if ok(tid) and tid in seen:
            r.issue(f"tasks[{i}].id", f"task id {tid!r} used twice")
        seen.add(tid)


def runs_for_setups_and_code(r: Reading, v: dict[str, Any], path: str) -> None:
    """A task that submits a setup or code says how its runs go (``run``); no other task has runs."""
    kind = _kind(v)
    if kind in ("setup", "code") and v["run"] is None:
        r.issue(join(path, "run"), "a setup task says how its runs go (duration_s, scenarios)")
    elif kind not in ("setup", "code") and v["run"] is not None:
        r.issue(join(path, "run"), "only a task that submits a setup or code has runs")


def checks_add_up(r: Reading, v: dict[str, Any], path: str) -> None:
    """The checks' points add up to the task's points."""
    points = [c["points"] for _, c in _checks(v) if ok(c["points"])]
    if points and ok(v["points"]) and abs(sum(points) - v["points"]) > 1e-9:
        r.issue(join(path, "points"), f"the checks' points add up to {sum(points):g}, not {v['points']:g}")


def check_names_differ(r: Reading, v: dict[str, Any], path: str) -> None:
    """Check names differ within a task."""
    seen: set[str] = set()
    for i, c in _checks(v):
        if ok(c["name"]) and c["name"] in seen:
            r.issue(join(join(join(path, "checks"), i), "name"), f"check name {c['name']!r} used twice")
        seen.add(c["name"])


def metrics_fit_the_submission(r: Reading, v: dict[str, Any], path: str) -> None:
    """A check's metric measures what the task submits (a run for setups and code, an answer, a recording);
    ``args.field`` names one of the task's answer fields."""
    kind = _kind(v)
    fields = {f for f in v["submit"][1]} if kind == "answer" else set()
    for i, c in _checks(v):
        cp = join(join(path, "checks"), i)
        m = MX.METRICS.get(c["metric"]) if ok(c["metric"]) else None
        if m is None:
            continue
        if kind and m.needs not in ("any", {"setup": "run", "code": "run"}.get(kind, kind)):
            r.issue(join(cp, "metric"), f"{c['metric']} measures a {m.needs}, and this task submits {kind}")
        args = c["args"] if ok(c["args"]) else {}
        if "field" in args and args["field"] not in fields:
            r.issue(join(join(cp, "args"), "field"), f"{args['field']!r} is not an answer field")


def check_scenarios_exist(r: Reading, v: dict[str, Any], path: str) -> None:
    """A check's ``scenarios`` name scenarios of the task's run."""
    run = v["run"]
    scenarios = run["scenarios"] if ok(run) and run is not None and ok(run["scenarios"]) else []
    names = {s["name"] for s in scenarios if ok(s)}
    for i, c in _checks(v):
        for s in c["scenarios"] if ok(c["scenarios"]) and c["scenarios"] else ():
            if s not in names:
                r.issue(join(join(join(path, "checks"), i), "scenarios"), f"no scenario named {s!r}")


def one_comparison(r: Reading, v: dict[str, Any], path: str) -> None:
    """A check compares in exactly one way: ``at_most``, ``at_least``, ``band`` or ``target`` (with a tolerance)."""
    forms = [k for k in COMPARISONS if v[k] is not None]
    if len(forms) != 1:
        r.issue(path, "give exactly one of at_most, at_least, band or target (with tolerance)")
    elif forms == ["target"] and v["tolerance"] is None:
        r.issue(join(path, "tolerance"), "a target needs a tolerance: a number, or a percentage like '5%'")


def metric_args_bound(r: Reading, v: dict[str, Any], path: str) -> None:
    """A check's ``args`` bind to its metric's keywords, and a ``truth`` they name is registered."""
    m = MX.METRICS.get(v["metric"]) if ok(v["metric"]) else None
    if m is None or not ok(v["args"]):
        return
    err = m.bind_error(v["args"])
    if err:
        r.issue(join(path, "args"), err)
    if "truth" in v["args"] and v["args"]["truth"] not in MX.TRUTHS:
        r.issue(join(join(path, "args"), "truth"), f"unknown truth {v['args']['truth']!r}")


def feedback_formats(r: Reading, v: dict[str, Any], path: str) -> None:
    """A check's ``feedback`` template formats with the fields a verdict fills in."""
    m = MX.METRICS.get(v["metric"]) if ok(v["metric"]) else None
    template, unit, label = v["feedback"], v["unit"], v["label"]
    if not template or not ok(template, unit, label):
        return
    try:
        template.format(value=1.0, target=1.0, limit=1.0, lo=0.0, hi=1.0, tolerance=1.0, scenario="s",
                        unit=unit if unit is not None else (m.unit if m else ""),
                        label=label if label is not None else (m.label if m else ""))
    except (KeyError, IndexError, ValueError) as exc:
        r.issue(join(path, "feedback"), f"template does not format: {exc!r}; use {{value}}, {{target}}, "
                                        "{limit}, {lo}, {hi}, {tolerance}, {unit}, {scenario}")


def choices_listed(r: Reading, v: dict[str, Any], path: str) -> None:
    """A ``choice`` answer field lists its choices."""
    if v["type"] == "choice" and not v["choices"]:
        r.issue(join(path, "choices"), "a choice field lists its choices")


def prefixes_name_settings(r: Reading, v: dict[str, Any], path: str) -> None:
    """Each prefix a setup task allows names at least one setting of the rig."""
    paths = r.rig.settings.paths if r.rig else ()
    for i, prefix in enumerate(v["allowed"] if ok(v["allowed"]) else ()):
        if ok(prefix) and not any(allows(prefix, p) for p in paths):
            r.issue(join(join(path, "allowed"), i), f"{prefix!r} names no setting of this rig")


def code_params_handed(r: Reading, v: dict[str, Any], path: str) -> None:
    """Code runs on a rig whose plant the grader keeps; its ``params`` are settings, never a disturbance."""
    if r.rig is not None and r.rig.name not in CODE_RIGS:
        r.issue(path, f"code runs on the {', '.join(CODE_RIGS)} rig only (the grader keeps its plant)")
    paths = r.rig.settings.paths if r.rig else ()
    for i, p in enumerate(v["params"] if ok(v["params"]) else ()):
        at = join(join(path, "params"), i)
        if p not in paths:
            r.issue(at, f"{p!r} is not a setting of this rig")
        elif p.startswith(SECRET_PREFIXES):
            r.issue(at, f"{p!r} is a disturbance: a hidden scenario's load is never handed to the student's code")


def scenarios_build(r: Reading, v: dict[str, Any], path: str) -> None:
    """Each scenario — the fixes, the run's base and its changes — builds a rig, and so does it with the
    baseline's changes over it."""
    if r.rig is None or not ok(v["base"], v["baseline"], v["scenarios"]):
        return
    fixes = r.top.get("fixes") if ok(r.top.get("fixes")) else {}
    for i, sc in enumerate(v["scenarios"]):
        if not ok(sc) or not ok(sc["changes"]):
            continue
        setup = {**(fixes or {}), **v["base"], **sc["changes"]}
        if whole(r, setup, join(join(join(path, "scenarios"), i), "changes")) is not None and v["baseline"]:
            whole(r, {**setup, **v["baseline"]}, join(path, "baseline"))


def one_visible_scenario(r: Reading, v: dict[str, Any], path: str) -> None:
    """At least one scenario is visible (the one the student runs); scenario names differ."""
    scenarios = [s for s in v["scenarios"] if ok(s)] if ok(v["scenarios"]) else []
    if scenarios and all(s["hidden"] for s in scenarios):
        r.issue(join(path, "scenarios"), "at least one scenario must be visible (the one the student runs)")
    names = [s["name"] for s in scenarios if ok(s["name"])]
    if len(set(names)) != len(names):
        r.issue(join(path, "scenarios"), "scenario names must differ")


def one_draw(r: Reading, v: dict[str, Any], path: str) -> None:
    """A spec is drawn one way: from a ``range`` or from ``choices``."""
    if not ok(v["range"], v["choices"]):
        return
    if (v["range"] is None) == (not v["choices"]):
        r.issue(path, "give exactly one of range: [lo, hi] or choices: [...]")
    elif v["range"] is not None and not v["range"][0] < v["range"][1]:
        r.issue(join(path, "range"), "must be [lo, hi] with lo < hi")


def spec_fits_its_setting(r: Reading, v: dict[str, Any], path: str) -> None:
    """A spec that sets a setting draws only values the setting accepts (both ends of its range, every choice)."""
    if r.rig is None or not v["setting"] or not ok(v["setting"], v["range"], v["choices"]):
        return
    setting = r.rig.settings[v["setting"]]
    for value in [*(v["range"] or ()), *(v["choices"] or ())]:
        try:
            setting.check(value)
        except SettingError as exc:
            r.issue(join(path, "setting"), f"{v['setting']} cannot take the spec's {value:g}: {exc.reason}")
            return


def check_specs_exist(r: Reading, v: dict[str, Any], path: str) -> None:
    """A check's ``{spec: NAME}`` names one of the task's specs."""
    specs = set(v["specs"]) if ok(v["specs"]) and v["specs"] else set()
    for i, c in _checks(v):
        for key in ("at_most", "at_least", "target"):
            form = c.get(key)
            name = form.get("spec") if isinstance(form, dict) else None
            if name is not None and name not in specs:
                known = f"; the task's specs: {', '.join(sorted(specs))}" if specs else "; the task declares no specs"
                r.issue(join(join(join(path, "checks"), i), key), f"no spec named {name!r}{known}")
