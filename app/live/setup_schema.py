"""A rig's setup as JSON Schema, derived from sim's declarations of its settings.

The schema is what ``/docs``, ``GET /api/v1/rigs`` and docs/api.md show;
the rule it states is the one sim applies (:meth:`SettingSet.validate`),
so a value the schema refuses is a value the API refuses. Each leaf is
the setting's own :meth:`sim.settings.Setting.json_schema`.
"""

from __future__ import annotations

from typing import Any

from sim.rigs import RigKind

#: The setting a live server may hold to a shorter range than sim's (Settings.min_sample_period_s).
SAMPLE_PERIOD = "rig.sample_period_s"


def setup_schema(kind: RigKind, title: str | None = None, min_sample_period_s: float | None = None) -> dict[str, Any]:
    """The JSON Schema of ``kind``'s setup: nested objects, every leaf a setting; no other key is allowed.

    ``min_sample_period_s``: the live server's own floor on the control period, stated where it is stricter
    than sim's range, so the document admits no period the server then refuses."""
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
        if s.path == SAMPLE_PERIOD and min_sample_period_s is not None and (s.minimum or 0) < min_sample_period_s:
            live = node["properties"][leaf]
            live.pop("exclusiveMinimum", None)
            live["minimum"] = min_sample_period_s
            live["description"] += f" On this server: at least {min_sample_period_s:g} s."
    if kind.settings.loop_unit.rules:
        root["x-loop-unit"] = kind.settings.loop_unit.describe()
    return root
