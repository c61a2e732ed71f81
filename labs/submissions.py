"""Reading what a student submits, strictly: anything malformed is a SubmissionFormatError.

Kept apart from grading because the two cost differently: a format error
spends no attempt, so it must be raised before any grading starts, with
the field at fault (``K``, ``setup.controller.pid.kp``, ``window.end_s``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

import sandbox
from sim.errors import SettingError
from sim.rigs import RIGS
from sim.settings import Value, Values, flatten
from sim.trace import Trace

from .errors import SubmissionFormatError
from .sheet import LabSheet, Task


@dataclass(frozen=True)
class Recording:
    """Samples of one of the student's own recordings, as the server stored them, and the setup in force."""

    samples: np.ndarray
    columns: tuple[str, ...]
    setup: Mapping[str, Value]

    @classmethod
    def from_json(cls, data: Any) -> Recording:
        """The offline form ``{"columns": [...], "samples": [[...], ...], "setup": {...}}``."""
        if not isinstance(data, Mapping):
            raise SubmissionFormatError("recording", "must be an object with columns, samples and setup")
        try:
            samples = np.asarray(data["samples"], dtype=float)
            columns = tuple(str(c) for c in data["columns"])
            setup = flatten(data.get("setup", {}))
        except (KeyError, TypeError, ValueError) as exc:
            raise SubmissionFormatError("recording", f"must have columns, samples and setup ({exc})") from None
        if samples.ndim != 2 or samples.shape[1] != len(columns):
            raise SubmissionFormatError("recording.samples", "must be rows of one number per column")
        return cls(samples, columns, setup)


def _number(field: str, raw: Any, unit: str) -> float:
    if isinstance(raw, Mapping):
        if set(raw) - {"value", "unit"} or "value" not in raw:
            raise SubmissionFormatError(field, "must be a number, or {\"value\": number, \"unit\": text}")
        if "unit" in raw and str(raw["unit"]) != unit:
            raise SubmissionFormatError(field, f"must be in {unit or 'no unit'}, got {raw['unit']!r}")
        raw = raw["value"]
    if isinstance(raw, bool) or not isinstance(raw, int | float) or not math.isfinite(raw):
        raise SubmissionFormatError(field, f"must be a finite number, got {raw!r}")
    return float(raw)


def parse_answer(task: Task, answer: Any) -> dict[str, float | str]:
    """Every answer field, typed; a missing, extra or mistyped field is a format error."""
    if not isinstance(answer, Mapping):
        raise SubmissionFormatError("answer", "must be an object of answer fields")
    known = {f.name for f in task.fields}
    for key in answer:
        if key not in known:
            raise SubmissionFormatError(str(key),
                                        f"not an answer field of this task; it has {', '.join(sorted(known))}")
    out: dict[str, float | str] = {}
    for f in task.fields:
        if f.name not in answer:
            raise SubmissionFormatError(f.name, "missing")
        raw = answer[f.name]
        if f.type == "choice":
            if raw not in f.choices:
                raise SubmissionFormatError(f.name, f"must be one of {', '.join(f.choices)}, got {raw!r}")
            out[f.name] = raw
            continue
        value = _number(f.name, raw, f.unit)
        if f.type == "integer" and value != int(value):
            raise SubmissionFormatError(f.name, f"must be a whole number, got {raw!r}")
        out[f.name] = value
    return out


def parse_setup(sheet: LabSheet, task: Task, answer: Any, variant: Values) -> Values:
    """The student's setup on their variant; only the task's allowed paths, each checked by its setting."""
    if not isinstance(answer, Mapping) or set(answer) != {"setup"} or not isinstance(answer["setup"], Mapping):
        raise SubmissionFormatError("setup", "the answer must be {\"setup\": {settings}}")
    rig = RIGS[sheet.rig]
    # Exactly what the task's JSON Schema offers (labs.schema_json): one definition, LabSheet.settable_paths.
    settable = set(sheet.settable_paths(task))
    try:
        flat = flatten(answer["setup"], rig.settings.paths)
    except SettingError as exc:
        raise SubmissionFormatError(f"setup.{exc.path}", exc.reason) from None
    for path in flat:
        if path in settable:
            continue
        if path not in rig.settings.paths:
            raise SubmissionFormatError(f"setup.{path}", f"not a setting of the {rig.name} rig")
        if path in sheet.task_locked_paths(task):
            raise SubmissionFormatError(f"setup.{path}", "set by the lab, not by the student")
        raise SubmissionFormatError(f"setup.{path}", f"this task lets you set only {', '.join(task.allowed)}")
    try:
        values = rig.settings.validate(flat, base=variant)
        rig.config(values)
    except SettingError as exc:
        raise SubmissionFormatError(f"setup.{exc.path}", exc.reason) from None
    return values


def parse_code(task: Task, answer: Any) -> str:
    """The controller's source: ``{"code": text}``, at most :data:`sandbox.MAX_CODE_BYTES`. Whether it compiles
    is found in the sandbox (never here: the server does not touch a student's code)."""
    if not isinstance(answer, Mapping) or set(answer) != {"code"}:
        raise SubmissionFormatError("code", "the answer must be {\"code\": \"the source of your Controller\"}")
    code = answer["code"]
    if not isinstance(code, str) or not code.strip():
        raise SubmissionFormatError("code", "must be the text of your controller")
    if len(code.encode("utf-8", errors="replace")) > sandbox.MAX_CODE_BYTES:
        raise SubmissionFormatError("code", f"longer than {sandbox.MAX_CODE_BYTES // 1024} KiB")
    return code


def parse_window(sheet: LabSheet, task: Task, answer: Any, recording: Recording | None,
                 variant: Values) -> Trace:
    """The window of the student's recording, checked to come from the lab's setup."""
    if recording is None:
        raise SubmissionFormatError("recording", "this task grades a window of one of your recordings")
    if not isinstance(answer, Mapping) or not isinstance(answer.get("window"), Mapping):
        raise SubmissionFormatError("window", "the answer must be {\"window\": {\"start_s\": …, \"end_s\": …}}")
    w = answer["window"]
    start = _number("window.start_s", w.get("start_s"), "s")
    end = _number("window.end_s", w.get("end_s"), "s")
    if end - start < max(task.min_duration_s, 0.0) or end <= start:
        raise SubmissionFormatError("window.end_s", f"the window must be at least {task.min_duration_s:g} s long")
    must = {**sheet.fixed, **{r.path: variant[r.path] for r in sheet.randomise}}
    for path, value in must.items():
        got = recording.setup.get(path, RIGS[sheet.rig].settings[path].default)
        same = math.isclose(got, value, rel_tol=1e-9) if isinstance(value, float) and isinstance(got, int | float) \
            else got == value
        if not same:
            # A randomised path's value is the student's to measure: neither number is said.
            said = f"the recording ran with {got!r}; this lab needs {value!r}" if path in sheet.fixed else \
                "the recording ran on another variant than yours: record on a session of this lab opened now " \
                "(after a redraw of the lab's variants, earlier sessions run the old ones)"
            raise SubmissionFormatError(f"recording.setup.{path}", said)
    missing = [c for c in (*task.columns, "t") if c not in recording.columns]
    if missing:
        raise SubmissionFormatError("recording.columns", f"the recording lacks {', '.join(missing)}")
    trace = Trace.from_array(recording.columns, recording.samples, dict(RIGS[sheet.rig].units)).window(start, end)
    if len(trace) < 2:
        raise SubmissionFormatError("window", "the window holds no samples of the recording")
    return trace

