"""A rig's setup as JSON Schema, derived from sim's declarations of its settings.

The schema is what ``/docs``, ``GET /api/v1/rigs`` and docs/api.md show;
the rule it states is the one sim applies (:meth:`SettingSet.validate`),
so a value the schema refuses is a value the API refuses. Each leaf is
the setting's own :meth:`sim.settings.Setting.json_schema`.
"""

from __future__ import annotations

from typing import Any

from sim.rigs import RigKind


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
        node["properties"][leaf] = s.json_schema(loop_unit)
    if kind.settings.loop_unit.rules:
        root["x-loop-unit"] = kind.settings.loop_unit.describe()
    return root
