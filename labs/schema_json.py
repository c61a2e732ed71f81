"""Each task's submission as JSON Schema, derived from the sheet and the rig's declarations."""

from __future__ import annotations

from typing import Any

import sandbox
from sim.rigs import RIGS

from .sheet import LabSheet, Task


def task_schema(sheet: LabSheet, task: Task) -> dict[str, Any]:
    if task.kind == "answer":
        props: dict[str, Any] = {}
        for f in task.fields:
            if f.type == "choice":
                props[f.name] = {"enum": list(f.choices), "title": f.label}
            else:
                props[f.name] = {"type": "number" if f.type == "number" else "integer", "title": f.label,
                                 "x-unit": f.unit}
        return {"type": "object", "properties": props, "required": [f.name for f in task.fields],
                "additionalProperties": False}
    if task.kind == "setup":
        rig = RIGS[sheet.rig]
        # The paths the parser accepts (labs.submissions.parse_setup): one definition, LabSheet.settable_paths.
        settings = {p: rig.settings[p].describe() for p in sheet.settable_paths(task)}
        return {"type": "object", "required": ["setup"], "additionalProperties": False,
                "properties": {"setup": {"type": "object", "additionalProperties": False,
                                         "x-settings": settings,
                                         "properties": {p: rig.settings[p].json_schema() for p in settings}}}}
    if task.kind == "code":
        return {"type": "object", "required": ["code"], "additionalProperties": False,
                "properties": {"code": {"type": "string", "minLength": 1, "maxLength": sandbox.MAX_CODE_BYTES,
                                        "title": "Your controller (Python)", "x-code": "python",
                                        "x-class": sandbox.CLASS_NAME, "x-measurements": list(sandbox.FIELDS),
                                        "x-params": ["sample_period_s", "u_min_v", "u_max_v", *task.params]}}}
    return {"type": "object", "required": ["window"], "additionalProperties": False,
            "properties": {"window": {"type": "object", "required": ["start_s", "end_s"],
                                      "properties": {"start_s": {"type": "number", "x-unit": "s"},
                                                     "end_s": {"type": "number", "x-unit": "s"}}}},
            "x-columns": list(task.columns), "x-min-duration-s": task.min_duration_s}
