"""What a student may read, and when: the one place that decides it.

A grade document (:meth:`labs.Grade.to_json`) holds everything — each
check's value, target and band, the plots of every run with their
envelopes, the hidden scenarios by name, the student's variant and the seeds
in the provenance. An instructor reads all of it. A student reads
:func:`student_view` of it, by the task's ``feedback`` setting and the
deadline:

- ``score_only``: the score and points; ``after_deadline``: nothing but when
  the feedback comes, until the deadline.
- A check against a truth the student must find (:func:`keeps_secret`)
  shows its verdict only, never the truth, its band or a number the grader
  measured — until the deadline has passed (a task with no deadline: never).
- Hidden scenarios are named "hidden scenario 1, 2, …" and their plots
  (which draw the scenario) are left out, until the deadline has passed.
- The provenance never shows the seeds; the variant (the values the student
  is asked to measure) only once the deadline has passed.

What a lab session shows of its setup is decided here too
(:func:`hidden_paths`): the paths a sheet randomises are the student's to
measure, so their values are not shown to them — except those of
:data:`READ_OFF_EVERY_SAMPLE`, which the student needs to run their bench and
which no lab can hide.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from datetime import datetime
from typing import Any

from . import metrics as MX
from .sheet import Check, LabSheet, Task

#: Randomised settings shown on the student's bench all the same. The control period: every recording's ``t``
#: column and every streamed sample's time give it to full precision, a student's controller is handed it
#: (``reset(params)``), and the session's clock is it — hiding it in the setup would hide nothing. A sheet
#: that draws it (sampling) makes its answers differ between students, not the period a secret.
READ_OFF_EVERY_SAMPLE: frozenset[str] = frozenset({"rig.sample_period_s"})


def session_locked_paths(sheet: LabSheet) -> frozenset[str]:
    """What a student's lab session may not change: the sheet's locks (:meth:`LabSheet.locked_paths`) less the
    drawn paths of :data:`READ_OFF_EVERY_SAMPLE`. Such a value is the student's own (their answers use it) but no
    secret, and it is where their bench opens, not a setting they may never leave: sampling asks them to run at
    longer and longer control periods. A sheet that fixes one keeps it locked."""
    return sheet.locked_paths() - (READ_OFF_EVERY_SAMPLE - frozenset(sheet.fixed))


def hidden_paths(sheet: LabSheet) -> frozenset[str]:
    """The student's own parameters: the sheet asks them to measure these, so their values are not shown to them
    (the sheet's randomised paths, :meth:`LabSheet.hidden_paths`, less :data:`READ_OFF_EVERY_SAMPLE`). They stay
    locked all the same (:meth:`LabSheet.locked_paths`)."""
    return sheet.hidden_paths() - READ_OFF_EVERY_SAMPLE


def student_view(grade_doc: Mapping[str, Any], task: Task, deadline: datetime | None,
                 now: datetime) -> dict[str, Any]:
    """The grade as the student may read it at ``now``, with the deadline (the task's, else the course's)."""
    past = deadline is None or now > deadline
    doc = visible(grade_doc, task, past, truths_shown=deadline is not None and now > deadline)
    if task.feedback == "after_deadline" and not past:
        doc["feedback_after"] = deadline
    return doc


def visible(grade_doc: Mapping[str, Any], task: Task, past_deadline: bool,
            truths_shown: bool = False) -> dict[str, Any]:
    """The grade as the sheet lets the student see it now (``feedback``: immediately, score_only, after_deadline).

    A check against a truth the student does not know (their variant's hidden value, or the answer itself)
    says whether they are within what was asked, never the truth, the band around it or their distance from
    it — one wrong answer would give them the right one. ``truths_shown``: once the deadline has passed.
    """
    doc = dict(grade_doc)
    if task.feedback == "immediately" or (task.feedback == "after_deadline" and past_deadline):
        doc = _provenance(doc, truths_shown)
        if truths_shown or "checks" not in doc:
            return doc
        checks = {c.name: c for c in task.checks}
        doc["checks"] = [_withheld(checks[c["name"]], c) if c.get("name") in checks and keeps_secret(checks[c["name"]])
                         else c for c in doc["checks"]]
        return _unnamed(doc, task)
    if task.feedback == "after_deadline":
        return {"lab": doc["lab"], "task": doc["task"], "student": doc["student"], "status": "graded",
                "feedback_after": task.deadline.isoformat() if task.deadline else None}
    return {k: doc[k] for k in ("lab", "task", "student", "score", "points", "max_points")}


def _provenance(doc: dict[str, Any], truths_shown: bool) -> dict[str, Any]:
    prov = doc.get("provenance")
    if isinstance(prov, Mapping):
        # The seeds redraw nothing without the server's key, but they are no business of the student's.
        drop = ("seeds",) if truths_shown else ("variant", "seeds")
        doc["provenance"] = {k: v for k, v in prov.items() if k not in drop}
    return doc


def _unnamed(doc: dict[str, Any], task: Task) -> dict[str, Any]:
    """Hidden scenarios as "hidden scenario N", and no plot of one: the student has not seen them."""
    hidden = [s.name for s in task.run.scenarios if s.hidden] if task.run is not None else []
    if not hidden:
        return doc
    names = {name: f"hidden scenario {i}" for i, name in enumerate(hidden, 1)}

    def rename(text: Any) -> Any:
        if not isinstance(text, str):
            return text
        # The longest first: a label is "<name> — hidden", and one name may contain another.
        for name in sorted(names, key=len, reverse=True):
            text = text.replace(f"{name} — hidden", names[name]).replace(name, names[name])
        return text

    doc["checks"] = [{**c, "scenario": rename(c.get("scenario")), "feedback": rename(c.get("feedback"))}
                     for c in doc["checks"]]
    doc["plots"] = [p for p in doc.get("plots") or [] if not p.get("hidden") and p.get("scenario") not in names]
    return doc


def keeps_secret(check: Check) -> bool:
    """Whether ``check`` compares with a truth the student must find themselves (see :func:`visible`)."""
    names = [check.truth, dict(check.args).get("truth")]
    return _is_distance(check) or any(n is not None and n not in MX.PUBLIC_TRUTHS for n in names)


def _is_distance(check: Check) -> bool:
    metric = MX.METRICS.get(check.metric)
    return metric is not None and metric.distance


def _withheld(check: Check, result: Mapping[str, Any]) -> dict[str, Any]:
    """``result`` as the student sees it: their own number (not a distance to the truth) and the verdict."""
    u = f" {check.unit}" if check.unit else ""
    if check.tolerance is not None:
        tol = f"{check.tolerance * 100:g} %" if check.relative else f"{check.tolerance:g}{u}"
    elif check.at_most is not None:
        tol = f"{check.at_most:g}{u}"
    else:
        tol = ""
    asked = f"within {tol} of the true value" if tol else "the true value"
    if _is_distance(check) and check.at_most is not None and check.tolerance is None:
        # A distance without a unit is a count of tolerances (system_id's model error): its label says the
        # condition ("K within 3 % and τ within 5 %"), and "at most 1 off" would read as a number of units.
        asked = f"at most {tol} off the true value" if check.unit else "met"
    # Only the student's own number is echoed: a distance to the truth (two of them pin it down) and a value
    # the grader measured (a tap's ring frequency is the next task's answer) are withheld too.
    metric = MX.METRICS.get(check.metric)
    own = result.get("value") if metric is not None and metric.needs == "answer" and not metric.distance else None
    label = check.label or check.name
    shown = f" {own:.3g}{u}" if isinstance(own, int | float) and math.isfinite(own) else ""
    verdict = asked if result.get("passed") else \
        asked.replace("at most", "more than", 1) if asked.startswith("at most") else "not " + asked
    if asked == "met":
        verdict = "yes" if result.get("passed") else "no"
    where = f" ({result['scenario']})" if result.get("scenario") else ""
    hint = f". {result['hint']}" if result.get("hint") else ""
    return {**result, "value": own, "target": None, "low": None, "high": None, "asked": asked,
            "feedback": f"{label}{shown}: {verdict}{where}{hint}"}
