"""The rules of a task's checks: a registered metric, its arguments, and one way to compare.

A check names a metric of :mod:`labs.metrics` (an uploaded sheet can use
only what is registered, never ship code), its ``args`` bound against the
metric's keywords, and exactly one of ``at_most``, ``at_least``, ``band``
or ``target`` (a number or a truth of the student's variant) with a
tolerance.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from . import metrics as MX
from .schema_fields import BAD, FieldRules, is_number
from .sheet import AnswerField, Check
from .yamlmarks import join

CHECK = {"name", "metric", "args", "points", "at_most", "at_least", "band", "target", "tolerance", "unit", "label",
         "feedback", "scenarios"}


class CheckRules(FieldRules):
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
            if points is not BAD and points < 0:
                self.issue(join(cp, "points"), "must be ≥ 0")
            args = self.mapping(c.get("args"), join(cp, "args"))
            m = MX.METRICS.get(mname) if mname is not BAD else None
            if mname is not BAD and m is None:
                self.issue(join(cp, "metric"), f"unknown metric {mname!r}; known: {', '.join(sorted(MX.METRICS))}")
            if m is not None:
                if kind and m.needs not in ("any", {"setup": "run", "code": "run"}.get(kind, kind)):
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
            if not is_number(value):
                self.issue(join(cp, form), "must be a number")
            kw[form] = value
        elif form == "band":
            if not (isinstance(value, list) and len(value) == 2 and all(is_number(v) for v in value)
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
            elif is_number(value):
                kw["target"] = float(value)
            else:
                self.issue(join(cp, "target"), "must be a number or {truth: NAME}")
            tol = c.get("tolerance")
            if isinstance(tol, str) and tol.strip().endswith("%"):
                try:
                    kw.update(tolerance=float(tol.strip()[:-1]) / 100.0, relative=True)
                except ValueError:
                    self.issue(join(cp, "tolerance"), "must be a number, or a percentage like '5%'")
            elif is_number(tol) and tol >= 0:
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
        if BAD in (name, mname, points):
            return None
        return Check(name, mname, float(points), tuple(sorted(args.items())), unit=unit, label=label,
                     feedback=template, scenarios=tuple(c.get("scenarios", []) or ()), **kw)

