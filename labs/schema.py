"""The rules of a lab sheet's front matter, checked field by field.

A :class:`Reader` walks the parsed front matter, builds the
:class:`~labs.sheet.LabSheet` and collects a :class:`SheetIssue` for every
rule broken, at the line of the field, and carries on: one pass shows the
instructor everything. Settings are checked by their declarations
(:mod:`sim.settings`), metrics against the registry (:mod:`labs.metrics`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from sim.errors import SettingError
from sim.rigs import RIGS
from sim.settings.spec import Value, number

from .schema_fields import BAD, SLUG, is_number
from .schema_tasks import TaskRules
from .sheet import LabSheet, Randomise, Task
from .yamlmarks import join

TOP = {"id", "title", "version", "rig", "seed", "fixes", "randomise", "tasks"}


class Reader(TaskRules):
    """Reads one sheet's front matter (:meth:`sheet`), collecting every issue on the way."""

    def sheet(self, body: str, sha: str) -> LabSheet | None:
        d = self.doc.value
        if not isinstance(d, dict):
            self.issue("", "the front matter must be a mapping of fields")
            return None
        self.unknown(d, TOP, "")
        sid = self.need(d, "id", "", str)
        if sid is not BAD and not SLUG.match(sid):
            self.issue("id", "must be lower-case letters, digits, '-' or '_' (a URL part)")
        title = self.need(d, "title", "", str)
        version = self.need(d, "version", "", (str, int))
        seed = self.need(d, "seed", "", int)
        rig = self.need(d, "rig", "", str)
        if rig is not BAD:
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
        if self.issues or BAD in (sid, title, version, seed, rig) or self.rig is None:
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
                    if not (isinstance(arg, list) and len(arg) == 2 and all(is_number(a) for a in arg)
                            and arg[0] < arg[1]):
                        self.issue(join(where, "range"), "must be [lo, hi], two numbers with lo < hi")
                        continue
                    lo, hi = (number({setting.path: setting.check(a)}, setting.path) for a in arg)
                    out.append(Randomise(setting.path, "range", lo, hi))
                elif kind == "relative":
                    if not (is_number(arg) and 0 < arg < 1):
                        self.issue(join(where, "relative"), "must be a fraction between 0 and 1 (0.1 is ±10 %)")
                        continue
                    base = setting.default
                    assert is_number(base)  # a float or int setting's default
                    lo, hi = sorted((base * (1 - arg), base * (1 + arg)))
                    setting.check(lo), setting.check(hi)
                    out.append(Randomise(setting.path, "range", lo, hi))
                else:
                    self.issue(join(where, str(kind)), "must be range, relative or choices")
            except SettingError as exc:
                self.issue(join(where, str(kind)), f"leaves the setting's valid range: {exc.reason}")
        return out

