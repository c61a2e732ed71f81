"""A rig's setup as JSON Schema, derived from sim's declarations of its settings.

The schema is what ``/docs``, ``GET /api/v1/rigs`` and docs/api.md show;
the rule it states is the one sim applies (:meth:`SettingSet.validate`),
so a value the schema refuses is a value the API refuses. Each leaf also
carries the setting's unit (``x-unit``), slider range (``x-slider``) and
when it applies (``x-when``).
"""

from __future__ import annotations

from typing import Any

from sim.rigs import RigKind
from sim.settings import Setting


def _leaf(s: Setting, loop_unit: str) -> dict[str, Any]:
    d = s.describe(loop_unit)
    out: dict[str, Any] = {"title": s.label, "description": s.description, "default": d["default"]}
    if s.kind in ("float", "int"):
        out["type"] = "number" if s.kind == "float" else "integer"
        out["exclusiveMinimum" if s.exclusive_minimum else "minimum"] = s.minimum
        out["exclusiveMaximum" if s.exclusive_maximum else "maximum"] = s.maximum
        out["x-slider"] = d["slider"]
    elif s.kind == "bool":
        out["type"] = "boolean"
    elif s.kind == "choice":
        out["type"] = "string"
        out["enum"] = list(s.choice_values)
        out["x-labels"] = dict(s.choices)
    else:
        out["type"] = "array"
        out["maxItems"] = s.max_items
        out["items"] = {"type": "array", "minItems": 2, "maxItems": 2, "items": {"type": "number"}}
    if d["unit"]:
        out["x-unit"] = d["unit"]
    if "unit_template" in d:
        out["x-unit-template"] = d["unit_template"]
    if s.when:
        out["x-when"] = d["when"]
        conditions = " and ".join(f"{w.path} is {' or '.join(map(str, w.values))}" for w in s.when)
        out["description"] += f" Applies when {conditions}."
    if s.kind in ("float", "int"):
        out["description"] += f" Valid: {s.range_text()}{' ' + d['unit'] if d['unit'] else ''}."
    return out


def setup_schema(kind: RigKind, title: str | None = None) -> dict[str, Any]:
    """The JSON Schema of ``kind``'s setup: nested objects, every leaf a setting; no other key is allowed."""
    defaults = kind.settings.defaults()
    loop_unit = kind.settings.loop_unit_of(defaults)
    root: dict[str, Any] = {"type": "object", "title": title or f"{kind.name.capitalize()}Setup",
                            "description": f"The setup of a {kind.title}. Send any part: it is merged over the "
                                           f"current setup (the defaults for a new session).",
                            "properties": {}, "additionalProperties": False}
    for s in kind.settings:
        node = root
        *parents, leaf = s.path.split(".")
        for part in parents:
            node = node["properties"].setdefault(part, {"type": "object", "properties": {},
                                                        "additionalProperties": False})
        node["properties"][leaf] = _leaf(s, loop_unit)
    if kind.settings.loop_unit.rules:
        root["x-loop-unit"] = kind.settings.loop_unit.describe()
    return root
