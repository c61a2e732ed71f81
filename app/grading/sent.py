"""What a submission sent, as its readers see it beside its grade: each number with its unit from the task.

Only what the student sent is shown (never the variant it ran on, never a default filled in): a
setup's units come from the rig's declarations and the lab's public fixed settings, a recording
window's times from the answer the server stored at filing (read off the student's own recording).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import labs
from sim.errors import SettingError
from sim.rigs import RIGS
from sim.settings import flatten

from .schemas import SentPublic, SentValue, SentWindow


def _number(raw: Any) -> Any:
    # An answer field may be sent as {"value": 1.2, "unit": "V·s/rad"}; the unit checked is the task's own.
    return raw.get("value") if isinstance(raw, Mapping) else raw


def _answer(task: labs.Task, answer: Mapping[str, Any]) -> list[SentValue]:
    return [SentValue(name=f.name, label=f.label or f.name, value=_number(answer[f.name]), unit=f.unit)
            for f in task.fields if f.name in answer]


def _setup(sheet: labs.LabSheet, answer: Mapping[str, Any]) -> list[SentValue]:
    settings = RIGS[sheet.rig].settings
    setup = answer.get("setup")
    if not isinstance(setup, Mapping):
        return []
    try:
        flat = flatten(setup, settings.paths)
    except SettingError:
        return []
    # {loop} in a gain's unit: what the lab fixes and the student sent say which loop (no variant value).
    loop = settings.loop_unit_of({**settings.defaults(), **sheet.fixed, **flat})
    out = []
    for path, value in flat.items():
        declared = settings[path] if path in settings.paths else None
        out.append(SentValue(name=path, label=declared.label if declared else path, value=value,
                             unit=declared.unit_in(loop) if declared else ""))
    return out


def _window(answer: Mapping[str, Any]) -> SentWindow | None:
    try:
        times = answer.get("window") or {}
        return SentWindow(session_id=str(answer["session_id"]), from_index=int(answer["from_index"]),
                          to_index=int(answer["to_index"]), start_s=times.get("start_s"), end_s=times.get("end_s"))
    except (KeyError, TypeError, ValueError):
        return None


def sent(sheet: labs.LabSheet | None, task: labs.Task | None, answer: Any) -> SentPublic:
    """The answer as stored, and read by the task it was for (``task`` None: the raw answer only)."""
    if sheet is None or task is None or not isinstance(answer, Mapping):
        return SentPublic(raw=answer)
    out = SentPublic(kind=task.kind, raw=answer)
    if task.kind == "answer":
        out.values = _answer(task, answer)
    elif task.kind == "setup":
        out.values = _setup(sheet, answer)
    elif task.kind == "code":
        out.code = answer.get("code") if isinstance(answer.get("code"), str) else None
    else:
        out.window = _window(answer)
    return out
