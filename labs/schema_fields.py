"""The rules every part of a lab sheet's front matter shares: reading a field, a mapping, a setting.

:class:`FieldRules` is the base of the sheet's reader (:mod:`labs.schema`):
it keeps the issues found, each at the line of its field, and reads the
basic shapes — a required field of a type, a mapping, settings checked by
their declarations (:mod:`sim.settings`) — so the task and check rules built
on it say only what is theirs.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from typing import Any, TypeGuard

from sim.errors import SettingError
from sim.rigs import RigKind
from sim.settings.spec import Value, flatten

from .errors import SheetIssue
from .yamlmarks import Located, join

SLUG = re.compile(r"^[a-z0-9][a-z0-9_-]{0,63}$")
#: What a missing or mistyped field reads as: the sheet is not built, the issue is already recorded.
BAD: Any = object()


def is_number(x: Any) -> TypeGuard[int | float]:
    """A finite int or float, and not a bool (YAML's ``yes`` is no number)."""
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def kind_name(kind: type | tuple[type, ...]) -> str:
    names = {str: "text", int: "a whole number", float: "a number", dict: "a mapping", list: "a list"}
    kinds = kind if isinstance(kind, tuple) else (kind,)
    return " or ".join(names.get(k, k.__name__) for k in kinds)


class FieldRules:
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
            return BAD
        value = data[key]
        if not isinstance(value, kind) or isinstance(value, bool) and bool not in (kind if isinstance(kind, tuple)
                                                                                  else (kind,)):
            self.issue(join(path, key), f"must be {kind_name(kind)}, got {value!r}")
            return BAD
        return value

    def mapping(self, value: Any, path: str) -> dict[str, Any]:
        if value is None:
            return {}
        if not isinstance(value, dict):
            self.issue(path, f"must be a mapping, got {value!r}")
            return {}
        return value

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

