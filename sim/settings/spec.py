"""What one setting of a rig is, and the rules every view of it shares.

A :class:`Setting` is declared once, in sim, with everything anyone needs
to show, check or vary it: its dotted path, type, unit, default, the range
in which it is valid, a narrower teaching range for sliders, a label, a
one-line description, and when it applies. The API's models and JSON
Schema, the experiment CLI's keys, the page's forms, the 3D view's options,
the CSV preamble and the lab sheets all read these declarations; none of
them types a default, a range or a unit again.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any, Literal

from ..errors import SettingError
from .paths import Value, Values, flatten, to_json

Kind = Literal["float", "int", "bool", "choice", "points"]
_TRUE, _FALSE = ("1", "true", "yes", "on"), ("0", "false", "no", "off")


@dataclass(frozen=True)
class When:
    """The setting applies only while the setting at ``path`` has one of ``values``."""

    path: str
    values: tuple[Value, ...]

    def holds(self, values: Mapping[str, Value]) -> bool:
        return values.get(self.path) in self.values

    def describe(self) -> dict[str, Any]:
        return {"path": self.path, "in": list(self.values)}


@dataclass(frozen=True)
class Setting:
    """One setting of a rig. Numbers are SI; ``unit`` may hold ``{loop}``, the loop's unit.

    ``minimum``/``maximum`` bound the valid range (inclusive unless the
    ``exclusive_*`` flag is set; a rig's numbers have both, an experiment's
    own key may leave a side open with None); ``slider`` is the range a student is
    offered first, inside the valid one. ``when`` lists conditions that must
    all hold for the setting to apply (it is kept, and checked, either way).
    """

    path: str
    kind: Kind
    default: Value
    label: str
    description: str
    unit: str = ""
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    exclusive_maximum: bool = False
    slider: tuple[float, float] | None = None
    step: float | None = None
    choices: tuple[tuple[str, str], ...] = ()
    when: tuple[When, ...] = ()
    #: For ``points``: the most [t, value] pairs.
    max_items: int = 0

    def __post_init__(self) -> None:
        # A declaration that contradicts itself is our bug: fail at import, loudly.
        if self.kind in ("float", "int"):
            self.check(self.default)
            if self.slider is not None:
                lo, hi = self.slider
                low = -math.inf if self.minimum is None else self.minimum
                high = math.inf if self.maximum is None else self.maximum
                if not (low <= lo < hi <= high):
                    raise AssertionError(f"{self.path}: slider {self.slider} outside the valid range")
        elif self.kind == "choice":
            if self.default not in self.choice_values:
                raise AssertionError(f"{self.path}: default {self.default!r} is not a choice")

    @property
    def section(self) -> str:
        return self.path.split(".", 1)[0]

    @property
    def choice_values(self) -> tuple[str, ...]:
        return tuple(v for v, _ in self.choices)

    def applies(self, values: Mapping[str, Value]) -> bool:
        return all(w.holds(values) for w in self.when)

    def unit_in(self, loop_unit: str) -> str:
        return self.unit.replace("{loop}", loop_unit)

    def range_text(self) -> str:
        lo = "(−∞" if self.minimum is None else f"({self.minimum:g}" if self.exclusive_minimum else f"[{self.minimum:g}"
        hi = "∞)" if self.maximum is None else f"{self.maximum:g})" if self.exclusive_maximum else f"{self.maximum:g}]"
        return f"{lo}, {hi}"

    def with_default(self, value: Any) -> Setting:
        """This setting with another default (an experiment's own choice for a rig setting), checked."""
        return replace(self, default=self.check(value))

    def parse(self, raw: Any) -> Value:
        """:meth:`check`, taking a number or a truth value also as text (a CLI's ``--set key=value``)."""
        if isinstance(raw, str) and self.kind in ("float", "int", "bool"):
            text = raw.strip().lower()
            try:
                if self.kind == "bool":
                    if text not in _TRUE + _FALSE:
                        raise ValueError(text)
                    return text in _TRUE
                raw = int(text) if self.kind == "int" else float(text)
            except ValueError:
                raise SettingError(self.path, f"expected a {self.kind}, got {raw!r}") from None
        return self.check(raw)

    def check(self, raw: Any) -> Value:
        """The value, if this setting can take ``raw``; else :class:`SettingError` naming the path.

        Numbers are strict: ``"1"`` and ``true`` are not numbers, and an
        int setting takes only whole numbers.
        """
        p = self.path
        if self.kind == "bool":
            if not isinstance(raw, bool):
                raise SettingError(p, f"must be true or false, got {raw!r}")
            return raw
        if self.kind == "choice":
            if not isinstance(raw, str) or raw not in self.choice_values:
                raise SettingError(p, f"must be one of {', '.join(self.choice_values)}, got {raw!r}")
            return raw
        if self.kind == "points":
            return self._check_points(raw)
        if isinstance(raw, bool) or not isinstance(raw, int | float):
            raise SettingError(p, f"must be a number, got {raw!r}")
        if self.kind == "int":
            if isinstance(raw, float) and not (math.isfinite(raw) and raw == int(raw)):
                raise SettingError(p, f"must be a whole number, got {raw!r}")
            value: float | int = int(raw)
        else:
            value = float(raw)
        if not math.isfinite(value):
            raise SettingError(p, f"must be finite, got {raw!r}")
        lo, hi = self.minimum, self.maximum
        low_bad = lo is not None and (value <= lo if self.exclusive_minimum else value < lo)
        high_bad = hi is not None and (value >= hi if self.exclusive_maximum else value > hi)
        if low_bad or high_bad:
            unit = f" {self.unit}" if self.unit and "{" not in self.unit else ""
            raise SettingError(p, f"must be in {self.range_text()}{unit}, got {raw!r}")
        return value

    def _check_points(self, raw: Any) -> tuple[tuple[float, float], ...]:
        p = self.path
        if not isinstance(raw, list | tuple):
            raise SettingError(p, f"must be a list of [t_s, value] pairs, got {raw!r}")
        if len(raw) > self.max_items:
            raise SettingError(p, f"at most {self.max_items} points, got {len(raw)}")
        points: list[tuple[float, float]] = []
        for k, pair in enumerate(raw):
            if (not isinstance(pair, list | tuple) or len(pair) != 2
                    or any(isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x)
                           for x in pair)):
                raise SettingError(f"{p}.{k}", f"must be a pair [t_s, value] of finite numbers, got {pair!r}")
            t, v = float(pair[0]), float(pair[1])
            if t < 0:
                raise SettingError(f"{p}.{k}", f"time must be ≥ 0 s, got {t!r}")
            points.append((t, v))
        # A table is its points in time order, whatever order they came in (JSON Schema cannot ask for one);
        # the sort is stable, so two points at one time are a jump there, from the first value to the second.
        return tuple(sorted(points, key=lambda point: point[0]))

    def describe(self, loop_unit: str = "") -> dict[str, Any]:
        """This declaration as JSON: what the page's form and ``--params`` show."""
        out: dict[str, Any] = {"path": self.path, "kind": self.kind, "default": to_json(self.default),
                               "label": self.label, "description": self.description,
                               "unit": self.unit_in(loop_unit) if loop_unit else self.unit}
        if "{loop}" in self.unit:
            out["unit_template"] = self.unit
        if self.kind in ("float", "int"):
            if self.minimum is not None:
                out.update(minimum=self.minimum, exclusive_minimum=self.exclusive_minimum)
            if self.maximum is not None:
                out.update(maximum=self.maximum, exclusive_maximum=self.exclusive_maximum)
            if self.slider or (self.minimum is not None and self.maximum is not None):
                out["slider"] = list(self.slider) if self.slider else [self.minimum, self.maximum]
            if self.step is not None:
                out["step"] = self.step
        if self.choices:
            out["choices"] = [list(c) for c in self.choices]
        if self.when:
            out["when"] = [w.describe() for w in self.when]
        if self.kind == "points":
            out["max_items"] = self.max_items
        return out

    def json_schema(self, loop_unit: str = "") -> dict[str, Any]:
        """This setting as a JSON Schema leaf, stating the rule :meth:`check` applies.

        The one emitter: a rig's setup schema (the API) and a setup task's
        submission schema (a lab) both call it. Beside the standard keys it
        carries the unit (``x-unit``), slider range (``x-slider``) and when
        it applies (``x-when``).
        """
        d = self.describe(loop_unit)
        out: dict[str, Any] = {"title": self.label, "description": self.description, "default": d["default"]}
        if self.kind in ("float", "int"):
            out["type"] = "number" if self.kind == "float" else "integer"
            if self.minimum is not None:
                out["exclusiveMinimum" if self.exclusive_minimum else "minimum"] = self.minimum
            if self.maximum is not None:
                out["exclusiveMaximum" if self.exclusive_maximum else "maximum"] = self.maximum
            if "slider" in d:
                out["x-slider"] = d["slider"]
        elif self.kind == "bool":
            out["type"] = "boolean"
        elif self.kind == "choice":
            out["type"] = "string"
            out["enum"] = list(self.choice_values)
            out["x-labels"] = dict(self.choices)
        else:
            out["type"] = "array"
            out["maxItems"] = self.max_items
            out["items"] = {"type": "array", "minItems": 2, "maxItems": 2,
                            "prefixItems": [{"type": "number", "minimum": 0}, {"type": "number"}]}
        if d["unit"]:
            out["x-unit"] = d["unit"]
        if "unit_template" in d:
            out["x-unit-template"] = d["unit_template"]
        if self.when:
            out["x-when"] = d["when"]
            conditions = " and ".join(f"{w.path} is {' or '.join(map(str, w.values))}" for w in self.when)
            out["description"] += f" Applies when {conditions}."
        if self.kind in ("float", "int"):
            out["description"] += f" Valid: {self.range_text()}{' ' + d['unit'] if d['unit'] else ''}."
        return out


@dataclass(frozen=True)
class LoopUnit:
    """Which unit ``{loop}`` stands for: the first rule whose setting has a listed value wins."""

    rules: tuple[tuple[str, tuple[tuple[str, str], ...]], ...] = ()
    otherwise: str = ""

    def of(self, values: Mapping[str, Value]) -> str:
        for path, mapping in self.rules:
            hit = dict(mapping).get(str(values.get(path)))
            if hit is not None:
                return hit
        return self.otherwise

    def describe(self) -> dict[str, Any]:
        return {"rules": [{"path": p, "units": dict(m)} for p, m in self.rules], "otherwise": self.otherwise}


@dataclass(frozen=True)
class SettingSet:
    """Every setting of one rig, in order, with the checks between them.

    ``checks`` are functions of the whole (flat) set of values that raise
    :class:`SettingError` for combinations no single range can express
    (``u_min_v < u_max_v``).
    """

    settings: tuple[Setting, ...]
    loop_unit: LoopUnit = field(default_factory=LoopUnit)
    checks: tuple[Any, ...] = ()

    def __post_init__(self) -> None:
        paths = [s.path for s in self.settings]
        dupes = {p for p in paths if paths.count(p) > 1}
        if dupes:
            raise AssertionError(f"settings declared twice: {sorted(dupes)}")
        for s in self.settings:
            if s.kind in ("float", "int") and (s.minimum is None or s.maximum is None):
                raise AssertionError(f"{s.path}: a rig's number needs a valid range")
            for w in s.when:
                if w.path not in paths:
                    raise AssertionError(f"{s.path}: applies when {w.path}, which is not a setting")

    def __iter__(self):
        return iter(self.settings)

    def __getitem__(self, path: str) -> Setting:
        for s in self.settings:
            if s.path == path:
                return s
        raise KeyError(path)

    @property
    def paths(self) -> tuple[str, ...]:
        return tuple(s.path for s in self.settings)

    def defaults(self) -> Values:
        return {s.path: s.default for s in self.settings}

    def under(self, prefix: str) -> tuple[Setting, ...]:
        return tuple(s for s in self.settings if s.path.startswith(prefix + "."))

    def validate(self, changes: Mapping[str, Any], base: Mapping[str, Value] | None = None) -> Values:
        """``base`` (the defaults if None) with ``changes`` applied, every value checked.

        ``changes`` is nested (``{"controller": {"pid": {"kp": 1}}}``) or flat
        (``{"controller.pid.kp": 1}``); an unknown path is an error, never ignored.
        """
        values = self.merge(changes, base)
        for check in self.checks:
            check(values)
        return values

    def merge(self, changes: Mapping[str, Any], base: Mapping[str, Value] | None = None) -> Values:
        """``base`` with ``changes`` applied, each value checked on its own, not yet against the others: the part
        of :meth:`validate` a JSON Schema can state (the API's document does; ``checks`` it cannot)."""
        values: Values = dict(self.defaults() if base is None else base)
        by_path = {s.path: s for s in self.settings}
        for path, raw in flatten(changes, by_path).items():
            setting = by_path.get(path)
            if setting is None:
                raise SettingError(path, f"not a setting of this rig{_hint(path, by_path)}")
            values[path] = setting.check(raw)
        return values

    def loop_unit_of(self, values: Mapping[str, Value]) -> str:
        return self.loop_unit.of(values)

    def plus(self, *settings: Setting) -> SettingSet:
        """This set with more settings (a rig variant that has more to set)."""
        return SettingSet(self.settings + settings, self.loop_unit, self.checks)


def _hint(path: str, by_path: Mapping[str, Setting]) -> str:
    section = path.rsplit(".", 1)[0]
    near = [p for p in by_path if p.startswith(section + ".")]
    return f"; {section} has {', '.join(near[:8])}" + ("…" if len(near) > 8 else "") if near else ""
