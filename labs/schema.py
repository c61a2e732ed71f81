"""The rules of a lab sheet's front matter, checked field by field.

A :class:`Reader` walks the parsed front matter, builds the
:class:`~labs.sheet.LabSheet` and collects a :class:`SheetIssue` for every
rule broken, at the line of the field, and carries on: one pass shows the
instructor everything. Settings are checked by their declarations
(:mod:`sim.settings`), metrics against the registry (:mod:`labs.metrics`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from datetime import datetime
from typing import Any

from sim.errors import SettingError
from sim.rigs import RIGS, RigKind
from sim.settings.spec import Value, flatten

from . import metrics as MX
from .errors import SheetIssue
from .sheet import FEEDBACK, AnswerField, Check, LabSheet, Randomise, RunSpec, Scenario, Task
from .yamlmarks import Located, join

SLUG = re.compile(r"^[a-z0-9][a-z0-9_-]{0,63}$")
TOP = {"id", "title", "version", "rig", "seed", "fixes", "randomise", "tasks"}
TASK = {"id", "title", "points", "submit", "run", "checks", "attempts", "cooldown_s", "deadline", "feedback"}
CHECK = {"name", "metric", "args", "points", "at_most", "at_least", "band", "target", "tolerance", "unit", "label",
         "feedback", "scenarios"}
RUN = {"duration_s", "base", "scenarios", "baseline", "plot"}
_BAD = object()


def _number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


class Reader:
    def __init__(self, doc: Located, file: str):
        self.doc = doc
        self.file = file
        self.issues: list[SheetIssue] = []
        self.rig: RigKind | None = None

    def issue(self, path: str, message: str) -> None:
        self.issues.append(SheetIssue(self.file, self.doc.line(path), path or "front matter", message))

    def unknown(self, data: Mapping[str, Any], allowed: set[str], path: str) -> None:
        for key in data:
            if key not in allowed:
                self.issue(join(path, str(key)), f"unknown field; expected one of {', '.join(sorted(allowed))}")

    def need(self, data: Mapping[str, Any], key: str, path: str, kind: type | tuple[type, ...]) -> Any:
        if key not in data:
            self.issue(path, f"missing field {key!r}")
            return _BAD
        value = data[key]
        if not isinstance(value, kind) or isinstance(value, bool) and bool not in (kind if isinstance(kind, tuple)
                                                                                  else (kind,)):
            self.issue(join(path, key), f"must be {_kind_name(kind)}, got {value!r}")
            return _BAD
        return value

    def mapping(self, value: Any, path: str) -> dict[str, Any]:
        if value is None:
            return {}
        if not isinstance(value, dict):
            self.issue(path, f"must be a mapping, got {value!r}")
            return {}
        return value

    # -- settings -----------------------------------------------------------------------------------------
    def settings(self, raw: Any, path: str) -> dict[str, Value]:
        """Flat, checked settings of the sheet's rig; every bad path is an issue at its line."""
        data = self.mapping(raw, path)
        if self.rig is None or not data:
            return {}
        try:
            flat = flatten(data, self.rig.settings.paths)
        except SettingError as exc:
            self.issue(path, exc.reason)
            return {}
        out: dict[str, Value] = {}
        for key, value in flat.items():
            try:
                setting = self.rig.settings[key]
            except KeyError:
                self.issue(join(path, key), f"not a setting of the {self.rig.name} rig")
                continue
            try:
                out[key] = setting.check(value)
            except SettingError as exc:
                self.issue(join(path, key), exc.reason)
        return out

    def whole(self, values: Mapping[str, Value], path: str, build: bool = True) -> dict[str, Value] | None:
        """Defaults + ``values`` checked as a whole (cross-checks), and built into a sim config."""
        assert self.rig is not None
        try:
            full = self.rig.settings.validate(values)
            if build:
                self.rig.config(full)
            return full
        except SettingError as exc:
            where = join(path, exc.path) if exc.path in values else path
            self.issue(where, f"{exc.path}: {exc.reason}" if where == path else exc.reason)
            return None

    # -- the sheet ------------------------------------------------------------------------------------------
    def sheet(self, body: str, sha: str) -> LabSheet | None:
        d = self.doc.value
        if not isinstance(d, dict):
            self.issue("", "the front matter must be a mapping of fields")
            return None
        self.unknown(d, TOP, "")
        sid = self.need(d, "id", "", str)
        if sid is not _BAD and not SLUG.match(sid):
            self.issue("id", "must be lower-case letters, digits, '-' or '_' (a URL part)")
        title = self.need(d, "title", "", str)
        version = self.need(d, "version", "", (str, int))
        seed = self.need(d, "seed", "", int)
        rig = self.need(d, "rig", "", str)
        if rig is not _BAD:
            self.rig = RIGS.get(rig)
            if self.rig is None:
                self.issue("rig", f"unknown rig {rig!r}; one of {', '.join(RIGS)}")
        fixes = self.settings(d.get("fixes"), "fixes")
        if self.rig is not None:
            self.whole(fixes, "fixes")
        randomise = self.randomise(d.get("randomise"), fixes)
        tasks: list[Task] = []
        raw_tasks = d.get("tasks")
        if not isinstance(raw_tasks, list) or not raw_tasks:
            self.issue("tasks", "a lab needs a list of at least one task")
        else:
            seen: set[str] = set()
            for i, raw in enumerate(raw_tasks):
                task = self.task(raw, f"tasks[{i}]", fixes)
                if task is not None:
                    if task.id in seen:
                        self.issue(f"tasks[{i}].id", f"task id {task.id!r} used twice")
                    seen.add(task.id)
                    tasks.append(task)
        if self.issues or _BAD in (sid, title, version, seed, rig) or self.rig is None:
            return None
        return LabSheet(sid, title, str(version), rig, seed, tuple(fixes.items()), tuple(randomise), tuple(tasks),
                        body, self.file, sha)

    def randomise(self, raw: Any, fixes: Mapping[str, Value]) -> list[Randomise]:
        data = self.mapping(raw, "randomise")
        out: list[Randomise] = []
        if self.rig is None:
            return out
        for path, spec in data.items():
            where = join("randomise", str(path))
            try:
                setting = self.rig.settings[str(path)]
            except KeyError:
                self.issue(where, f"not a setting of the {self.rig.name} rig")
                continue
            if path in fixes:
                self.issue(where, "is also fixed; a setting is either fixed or randomised")
                continue
            if not isinstance(spec, dict) or len(spec) != 1:
                self.issue(where, "must be one of {range: [lo, hi]}, {relative: r} or {choices: [...]}")
                continue
            (kind, arg), = spec.items()
            numeric = setting.kind in ("float", "int")
            try:
                if kind == "choices":
                    if not isinstance(arg, list) or not arg:
                        self.issue(join(where, "choices"), "must be a non-empty list")
                        continue
                    out.append(Randomise(setting.path, "choices", choices=tuple(setting.check(c) for c in arg)))
                elif kind in ("range", "relative") and not numeric:
                    self.issue(join(where, kind), f"a {setting.kind} setting varies by choices only")
                elif kind == "range":
                    if not (isinstance(arg, list) and len(arg) == 2 and all(_number(a) for a in arg)
                            and arg[0] < arg[1]):
                        self.issue(join(where, "range"), "must be [lo, hi], two numbers with lo < hi")
                        continue
                    lo, hi = (float(setting.check(a)) for a in arg)
                    out.append(Randomise(setting.path, "range", lo, hi))
                elif kind == "relative":
                    if not (_number(arg) and 0 < arg < 1):
                        self.issue(join(where, "relative"), "must be a fraction between 0 and 1 (0.1 is ±10 %)")
                        continue
                    base = float(setting.default)  # type: ignore[arg-type]
                    lo, hi = sorted((base * (1 - arg), base * (1 + arg)))
                    setting.check(lo), setting.check(hi)
                    out.append(Randomise(setting.path, "range", lo, hi))
                else:
                    self.issue(join(where, str(kind)), "must be range, relative or choices")
            except SettingError as exc:
                self.issue(join(where, str(kind)), f"leaves the setting's valid range: {exc.reason}")
        return out

    # -- tasks --------------------------------------------------------------------------------------------
    def task(self, raw: Any, path: str, fixes: Mapping[str, Value]) -> Task | None:
        if not isinstance(raw, dict):
            self.issue(path, "a task must be a mapping")
            return None
        n0 = len(self.issues)
        self.unknown(raw, TASK, path)
        tid = self.need(raw, "id", path, str)
        if tid is not _BAD and not SLUG.match(tid):
            self.issue(join(path, "id"), "must be lower-case letters, digits, '-' or '_'")
        title = self.need(raw, "title", path, str)
        points = self.need(raw, "points", path, (int, float))
        if points is not _BAD and not points > 0:
            self.issue(join(path, "points"), "must be positive")
        attempts = raw.get("attempts")
        if attempts is not None and (not isinstance(attempts, int) or isinstance(attempts, bool) or attempts < 1):
            self.issue(join(path, "attempts"), "must be a whole number ≥ 1 (leave it out for no limit)")
        cooldown = raw.get("cooldown_s", 0)
        if not _number(cooldown) or cooldown < 0:
            self.issue(join(path, "cooldown_s"), "must be a number of seconds ≥ 0")
        deadline = self.deadline(raw.get("deadline"), join(path, "deadline"))
        feedback = raw.get("feedback", "immediately")
        if feedback not in FEEDBACK:
            self.issue(join(path, "feedback"), f"must be one of {', '.join(FEEDBACK)}")
        kind, fields, allowed, columns, min_dur = self.submit(raw.get("submit"), join(path, "submit"), fixes)
        run = None
        if kind == "setup":
            run = self.run(raw.get("run"), join(path, "run"), fixes)
        elif "run" in raw:
            self.issue(join(path, "run"), "only a task that submits a setup has runs")
        names = tuple(s.name for s in run.scenarios) if run else ()
        checks = self.checks(raw.get("checks"), join(path, "checks"), kind, fields, names)
        if checks and points is not _BAD and abs(sum(c.points for c in checks) - points) > 1e-9:
            self.issue(join(path, "points"), f"the checks' points add up to {sum(c.points for c in checks):g}, "
                                             f"not {points:g}")
        if len(self.issues) > n0 or kind is None:
            return None
        return Task(tid, title, float(points), kind, tuple(checks), fields, allowed, run, columns, min_dur,
                    attempts, float(cooldown), deadline, feedback)

    def deadline(self, raw: Any, path: str) -> datetime | None:
        if raw is None:
            return None
        if isinstance(raw, datetime):
            value = raw
        else:
            try:
                value = datetime.fromisoformat(str(raw))
            except ValueError:
                self.issue(path, "must be an ISO date-time, e.g. 2027-01-31T23:59:00+00:00")
                return None
        if value.tzinfo is None:
            self.issue(path, "needs a time zone (…Z or +01:00): a deadline must mean one instant")
            return None
        return value

    def submit(self, raw: Any, path: str, fixes: Mapping[str, Value]):
        none = (None, (), (), (), 0.0)
        if not isinstance(raw, dict) or len(raw) != 1:
            self.issue(path, "must name one of answer, setup or recording")
            return none
        (kind, spec), = raw.items()
        where = join(path, str(kind))
        if kind == "answer":
            data = self.mapping(spec, where)
            if not data:
                self.issue(where, "an answer needs at least one field")
            fields = []
            for name, f in data.items():
                fp = join(where, str(name))
                f = self.mapping(f, fp)
                ftype = f.get("type", "number")
                if ftype not in ("number", "integer", "choice"):
                    self.issue(join(fp, "type"), "must be number, integer or choice")
                    continue
                choices = f.get("choices", [])
                if ftype == "choice" and (not isinstance(choices, list) or not choices):
                    self.issue(join(fp, "choices"), "a choice field lists its choices")
                    continue
                self.unknown(f, {"type", "unit", "label", "choices"}, fp)
                fields.append(AnswerField(str(name), ftype, str(f.get("unit", "")), str(f.get("label", name)),
                                          tuple(str(c) for c in choices)))
            return "answer", tuple(fields), (), (), 0.0
        if kind == "setup":
            data = self.mapping(spec, where)
            allowed = data.get("allowed")
            if not isinstance(allowed, list) or not allowed or not all(isinstance(a, str) for a in allowed):
                self.issue(join(where, "allowed"), "list the setting prefixes the student may set")
                return none
            paths = self.rig.settings.paths if self.rig else ()
            for i, prefix in enumerate(allowed):
                if not any(p == prefix or p.startswith(prefix + ".") for p in paths):
                    self.issue(join(join(where, "allowed"), i), f"{prefix!r} names no setting of this rig")
            return "setup", (), tuple(allowed), (), 0.0
        if kind == "recording":
            data = self.mapping(spec, where)
            columns = data.get("columns", ["t"])
            if self.rig is not None:
                for c in columns:
                    if c not in self.rig.columns:
                        self.issue(join(where, "columns"), f"{c!r} is not a column of the {self.rig.name} rig")
            dur = data.get("min_duration_s", 0.0)
            if not _number(dur) or dur < 0:
                self.issue(join(where, "min_duration_s"), "must be a number of seconds ≥ 0")
                dur = 0.0
            return "recording", (), (), tuple(columns), float(dur)
        self.issue(where, "must be answer, setup or recording")
        return none

    def run(self, raw: Any, path: str, fixes: Mapping[str, Value]) -> RunSpec | None:
        data = self.mapping(raw, path)
        if not data:
            self.issue(path, "a setup task says how its runs go (duration_s, scenarios)")
            return None
        self.unknown(data, RUN, path)
        dur = data.get("duration_s")
        if not _number(dur) or not 0 < dur <= 600:
            self.issue(join(path, "duration_s"), "must be a number of seconds in (0, 600]")
            dur = 1.0
        base = self.settings(data.get("base"), join(path, "base"))
        baseline = self.settings(data.get("baseline"), join(path, "baseline"))
        scenarios = []
        raw_sc = data.get("scenarios")
        if not isinstance(raw_sc, list) or not raw_sc:
            self.issue(join(path, "scenarios"), "list at least one scenario")
            raw_sc = []
        for i, sc in enumerate(raw_sc):
            sp = join(join(path, "scenarios"), i)
            sc = self.mapping(sc, sp)
            self.unknown(sc, {"name", "changes", "seed", "hidden"}, sp)
            name = self.need(sc, "name", sp, str)
            seed = sc.get("seed", i)
            if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
                self.issue(join(sp, "seed"), "must be a whole number ≥ 0")
                seed = 0
            changes = self.settings(sc.get("changes"), join(sp, "changes"))
            if self.rig is not None and self.whole({**fixes, **base, **changes}, join(sp, "changes")) is not None \
                    and baseline:
                self.whole({**fixes, **base, **changes, **baseline}, join(path, "baseline"))
            if name is not _BAD:
                scenarios.append(Scenario(name, tuple(changes.items()), seed, bool(sc.get("hidden", False))))
        if scenarios and all(s.hidden for s in scenarios):
            self.issue(join(path, "scenarios"), "at least one scenario must be visible (the one the student runs)")
        if len({s.name for s in scenarios}) != len(scenarios):
            self.issue(join(path, "scenarios"), "scenario names must differ")
        plot = self.mapping(data.get("plot"), join(path, "plot"))
        signal = plot.get("signal", "")
        if signal and self.rig is not None and signal not in self.rig.columns:
            self.issue(join(join(path, "plot"), "signal"), f"{signal!r} is not a column of the {self.rig.name} rig")
        return RunSpec(float(dur), tuple(base.items()), tuple(scenarios), tuple(baseline.items()), str(signal),
                       float(plot.get("from_s", 0.0)))

    def checks(self, raw: Any, path: str, kind: str | None, fields: tuple[AnswerField, ...],
               scenario_names: tuple[str, ...]) -> list[Check]:
        if not isinstance(raw, list) or not raw:
            self.issue(path, "a task needs a list of at least one check")
            return []
        out, seen = [], set()
        for i, c in enumerate(raw):
            cp = join(path, i)
            c = self.mapping(c, cp)
            self.unknown(c, CHECK, cp)
            name = self.need(c, "name", cp, str)
            if name in seen:
                self.issue(join(cp, "name"), f"check name {name!r} used twice")
            seen.add(name)
            mname = self.need(c, "metric", cp, str)
            points = self.need(c, "points", cp, (int, float))
            if points is not _BAD and points < 0:
                self.issue(join(cp, "points"), "must be ≥ 0")
            args = self.mapping(c.get("args"), join(cp, "args"))
            m = MX.METRICS.get(mname) if mname is not _BAD else None
            if mname is not _BAD and m is None:
                self.issue(join(cp, "metric"), f"unknown metric {mname!r}; known: {', '.join(sorted(MX.METRICS))}")
            if m is not None:
                if kind and m.needs not in ("any", {"setup": "run"}.get(kind, kind)):
                    self.issue(join(cp, "metric"), f"{mname} measures a {m.needs}, and this task submits {kind}")
                err = m.bind_error(args)
                if err:
                    self.issue(join(cp, "args"), err)
                if "field" in args and args["field"] not in {f.name for f in fields}:
                    self.issue(join(join(cp, "args"), "field"), f"{args['field']!r} is not an answer field")
                if "truth" in args and args["truth"] not in MX.TRUTHS:
                    self.issue(join(join(cp, "args"), "truth"), f"unknown truth {args['truth']!r}")
            check = self.comparison(c, cp, name, mname, points, args, m)
            for s in c.get("scenarios", []) or []:
                if s not in scenario_names:
                    self.issue(join(cp, "scenarios"), f"no scenario named {s!r}")
            if check is not None:
                out.append(check)
        return out

    def comparison(self, c: Mapping[str, Any], cp: str, name: Any, mname: Any, points: Any, args: dict[str, Any],
                   m: MX.Metric | None) -> Check | None:
        forms = [k for k in ("at_most", "at_least", "band", "target") if k in c]
        if len(forms) != 1:
            self.issue(cp, "give exactly one of at_most, at_least, band or target (with tolerance)")
            return None
        kw: dict[str, Any] = {}
        form = forms[0]
        value = c[form]
        if form in ("at_most", "at_least"):
            if not _number(value):
                self.issue(join(cp, form), "must be a number")
            kw[form] = value
        elif form == "band":
            if not (isinstance(value, list) and len(value) == 2 and all(_number(v) for v in value)
                    and value[0] <= value[1]):
                self.issue(join(cp, "band"), "must be [lo, hi] with lo ≤ hi")
            else:
                kw["band"] = (float(value[0]), float(value[1]))
        else:
            if isinstance(value, dict) and set(value) == {"truth"}:
                if value["truth"] not in MX.TRUTHS:
                    self.issue(join(cp, "target"), f"unknown truth {value['truth']!r}; known: "
                                                   f"{', '.join(sorted(MX.TRUTHS))}")
                kw["truth"] = value["truth"]
            elif _number(value):
                kw["target"] = float(value)
            else:
                self.issue(join(cp, "target"), "must be a number or {truth: NAME}")
            tol = c.get("tolerance")
            if isinstance(tol, str) and tol.strip().endswith("%"):
                try:
                    kw.update(tolerance=float(tol.strip()[:-1]) / 100.0, relative=True)
                except ValueError:
                    self.issue(join(cp, "tolerance"), "must be a number, or a percentage like '5%'")
            elif _number(tol) and tol >= 0:
                kw["tolerance"] = float(tol)
            else:
                self.issue(join(cp, "tolerance"), "a target needs a tolerance: a number, or a percentage like '5%'")
        unit = str(c.get("unit", m.unit if m else ""))
        label = str(c.get("label", m.label if m else ""))
        template = str(c.get("feedback", ""))
        if template:
            try:
                template.format(value=1.0, target=1.0, limit=1.0, lo=0.0, hi=1.0, tolerance=1.0, unit=unit,
                                scenario="s", label=label)
            except (KeyError, IndexError, ValueError) as exc:
                self.issue(join(cp, "feedback"), f"template does not format: {exc!r}; use {{value}}, {{target}}, "
                                                 "{limit}, {lo}, {hi}, {tolerance}, {unit}, {scenario}")
        if _BAD in (name, mname, points):
            return None
        return Check(name, mname, float(points), tuple(sorted(args.items())), unit=unit, label=label,
                     feedback=template, scenarios=tuple(c.get("scenarios", []) or ()), **kw)


def _kind_name(kind: type | tuple[type, ...]) -> str:
    names = {str: "text", int: "a whole number", float: "a number", dict: "a mapping", list: "a list"}
    kinds = kind if isinstance(kind, tuple) else (kind,)
    return " or ".join(names.get(k, k.__name__) for k in kinds)
