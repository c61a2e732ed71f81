"""The rules of a lab's tasks: points, limits, what the student submits and how a setup is run.

A task submits an answer (typed fields with units), a setup (only the
setting prefixes it allows), a window of a recording (its columns and
shortest length) or code (a controller run in the sandbox, with the
settings its ``reset`` may read); a setup or code task says how its runs
go — the base settings, the visible and hidden scenarios, the baseline
beside them, the plot.
"""

from __future__ import annotations

from collections.abc import Mapping
from datetime import datetime
from typing import Any

from sim.settings.spec import Value

from .schema_checks import CheckRules
from .schema_fields import BAD, SLUG, is_number
from .sheet import FEEDBACK, AnswerField, RunSpec, Scenario, Task, TaskKind
from .yamlmarks import join

TASK = {"id", "title", "points", "submit", "run", "checks", "attempts", "cooldown_s", "deadline", "feedback"}
RUN = {"duration_s", "base", "scenarios", "baseline", "plot"}
#: What ``submit`` reads as: (kind, answer fields, allowed prefixes or code params, recording columns,
#: shortest window).
Submission = tuple[TaskKind | None, tuple[AnswerField, ...], tuple[str, ...], tuple[str, ...], float]
#: Rigs a code task can run on: those with a stepper that keeps the plant in the grader (sim.stepwise).
CODE_RIGS = ("fractional",)
#: Settings never handed to a student's code: the loads are the disturbances a hidden scenario varies.
SECRET_PREFIXES = ("load.",)


class TaskRules(CheckRules):
    def task(self, raw: Any, path: str, fixes: Mapping[str, Value]) -> Task | None:
        if not isinstance(raw, dict):
            self.issue(path, "a task must be a mapping")
            return None
        n0 = len(self.issues)
        self.unknown(raw, TASK, path)
        tid = self.need(raw, "id", path, str)
        if tid is not BAD and not SLUG.match(tid):
            self.issue(join(path, "id"), "must be lower-case letters, digits, '-' or '_'")
        title = self.need(raw, "title", path, str)
        points = self.need(raw, "points", path, (int, float))
        if points is not BAD and not points > 0:
            self.issue(join(path, "points"), "must be positive")
        attempts = raw.get("attempts")
        if attempts is not None and (not isinstance(attempts, int) or isinstance(attempts, bool) or attempts < 1):
            self.issue(join(path, "attempts"), "must be a whole number ≥ 1 (leave it out for no limit)")
        cooldown = raw.get("cooldown_s", 0)
        if not is_number(cooldown) or cooldown < 0:
            self.issue(join(path, "cooldown_s"), "must be a number of seconds ≥ 0")
        deadline = self.deadline(raw.get("deadline"), join(path, "deadline"))
        feedback = raw.get("feedback", "immediately")
        if feedback not in FEEDBACK:
            self.issue(join(path, "feedback"), f"must be one of {', '.join(FEEDBACK)}")
        kind, fields, allowed, columns, min_dur = self.submit(raw.get("submit"), join(path, "submit"), fixes)
        run = None
        if kind in ("setup", "code"):
            run = self.run(raw.get("run"), join(path, "run"), fixes)
        elif "run" in raw:
            self.issue(join(path, "run"), "only a task that submits a setup or code has runs")
        names = tuple(s.name for s in run.scenarios) if run else ()
        checks = self.checks(raw.get("checks"), join(path, "checks"), kind, fields, names)
        if checks and points is not BAD and abs(sum(c.points for c in checks) - points) > 1e-9:
            self.issue(join(path, "points"), f"the checks' points add up to {sum(c.points for c in checks):g}, "
                                             f"not {points:g}")
        if len(self.issues) > n0 or kind is None:
            return None
        params = allowed if kind == "code" else ()
        allowed = allowed if kind == "setup" else ()
        return Task(tid, title, float(points), kind, tuple(checks), fields, allowed, params, run, columns, min_dur,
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

    def submit(self, raw: Any, path: str, fixes: Mapping[str, Value]) -> Submission:
        none: Submission
        none = (None, (), (), (), 0.0)
        if not isinstance(raw, dict) or len(raw) != 1:
            self.issue(path, "must name one of answer, setup, recording or code")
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
            if not is_number(dur) or dur < 0:
                self.issue(join(where, "min_duration_s"), "must be a number of seconds ≥ 0")
                dur = 0.0
            return "recording", (), (), tuple(columns), float(dur)
        if kind == "code":
            data = self.mapping(spec, where) if spec is not None else {}
            self.unknown(data, {"params"}, where)
            if self.rig is not None and self.rig.name not in CODE_RIGS:
                self.issue(where, f"code runs on the {', '.join(CODE_RIGS)} rig only (the grader keeps its plant)")
            params = data.get("params", [])
            if not isinstance(params, list) or not all(isinstance(p, str) for p in params):
                self.issue(join(where, "params"), "list the setting paths the code's reset(params) receives")
                return none
            paths = self.rig.settings.paths if self.rig else ()
            for i, p in enumerate(params):
                if p not in paths:
                    self.issue(join(join(where, "params"), i), f"{p!r} is not a setting of this rig")
                elif p.startswith(SECRET_PREFIXES):
                    self.issue(join(join(where, "params"), i), f"{p!r} is a disturbance: a hidden scenario's load "
                                                               "is never handed to the student's code")
            return "code", (), tuple(params), (), 0.0
        self.issue(where, "must be answer, setup, recording or code")
        return none

    def run(self, raw: Any, path: str, fixes: Mapping[str, Value]) -> RunSpec | None:
        data = self.mapping(raw, path)
        if not data:
            self.issue(path, "a setup task says how its runs go (duration_s, scenarios)")
            return None
        self.unknown(data, RUN, path)
        dur = data.get("duration_s")
        if not is_number(dur) or not 0 < dur <= 600:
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
            if name is not BAD:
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
