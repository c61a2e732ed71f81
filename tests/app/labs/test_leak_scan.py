"""The leak scan: nothing a student can read gives away a value drawn for them, before the deadline.

For every task of every built-in lab, three students of one course submit over the REST API — one the
reference answer (labs/builtin/<lab>/reference.py, worked on that student's own variant), two plausible
wrong ones — and everything each of them can then read (the labs, each lab's page, their lab sessions,
their recordings' preamble, what their 3D view draws, each submission's 202 and its grade, their submission
list, the gradebook if they may, the OpenAPI document, every refusal) is scanned for each value drawn for
them, in full and as 4 and 5 significant digits and 3 and 4 decimals (a student's own numbers echoed back
excepted). None may be found before the deadline; after it, each value is in the grades of the tasks whose
sheet shows feedback.

One drawn value is measurable, not secret, and is not looked for: the control period
(``rig.sample_period_s``, drawn by sampling so that its alias and encoder answers differ between students).
Every recording's ``t`` column and every streamed sample's time give it to full precision, a student's
controller is handed it, and a student needs it to run their bench, so the session shows it
(labs.feedback.READ_OFF_EVERY_SAMPLE). The scan keeps to exactly that one path: every other drawn value —
the load cell's arm, the encoder's lines, a motor's K and τ — is looked for everywhere, and a test below
holds the product's hidden paths to "all that is drawn but the period".

The submissions go in and are read back over HTTP; they are graded in the test's process by the job every
worker runs (app.grading.jobs.grade_submission), which the REST path would only wait for.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import math
import re
import sys
import time
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import pytest

import labs
from app.grading import jobs
from app.viewer.options import scene_options

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("grading_helpers", HERE / "grading_helpers.py")
H = importlib.util.module_from_spec(_spec)
sys.modules["grading_helpers"] = H
_spec.loader.exec_module(H)

# A tap that makes the cell ring, with the cell's noise off as the sheet allows (the reference's own).
TAP = {"load": {"profile": {"kind": "step", "amplitude": 3.0, "start_s": 0.02}}, "rig": {"loadcell": {"noise_n": 0.0}}}
ZERO_CODE = """class Controller:
    def reset(self, params):
        pass

    def step(self, t, m):
        return 0.0
"""
FAILING_CODE = """class Controller:
    def reset(self, params):
        self.n = 0

    def step(self, t, m):
        self.n += 1
        if self.n > 50:
            raise RuntimeError("lost")
        return 1.0
"""
STUDENTS = ("ref", "low", "high")
#: Drawn, but read off every sample: see the module's docstring.
MEASURABLE = frozenset({"rig.sample_period_s"})


def _reference(lab_id: str) -> Any:
    return importlib.import_module(f"labs.builtin.{lab_id}.reference")


def _scaled(doc: Any, factor: float) -> Any:
    """Every number of an answer or a setup times ``factor``: a plausible wrong answer of the same shape."""
    if isinstance(doc, dict):
        return {k: _scaled(v, factor) for k, v in doc.items()}
    if isinstance(doc, bool) or not isinstance(doc, int | float):
        return doc
    return float(f"{doc * factor:.4g}")


def _wrong(task: labs.Task, answer: Any, which: str) -> Any:
    if task.kind == "code":
        return {"code": ZERO_CODE if which == "low" else FAILING_CODE}
    return _scaled(answer, 0.55 if which == "low" else 1.8)


def _digits(form: str) -> int:
    return len(re.sub(r"[^0-9]", "", form.split("e")[0]).strip("0"))


def _forms(value: float) -> set[str]:
    """How a drawn value would be printed: in full, and as 4 and 5 significant digits, 3 and 4 decimals where
    those keep 4 digits. Fewer are left out: a value drawn within ±10 % of a nominal the sheet states (1.0102 s
    beside 1.01 s, which 4 significant digits print as 1.01) rounds to it as often as not, and a short value
    (a 2, a 0.5) is in every response."""
    if isinstance(value, int):  # a choice (encoder lines): as it is, if it is not short
        return {str(value)} if _digits(str(value)) >= 3 else set()
    out = {f for f in (repr(value), f"{value:.4g}", f"{value:.5g}", f"{value:.3f}", f"{value:.4f}") if _digits(f) >= 4}
    return out | {re.sub(r"e([+-])0(\d)", r"e\1\2", f) for f in out}  # JSON's 7.8864e-5, Python's 7.8864e-05


def _numbers(value: Any) -> set[str]:
    """The forms of every number a student sent: their own numbers echoed back are no leak."""
    if isinstance(value, dict):
        return set().union(*(_numbers(v) for v in value.values())) if value else set()
    if isinstance(value, list):
        return set().union(*(_numbers(v) for v in value)) if value else set()
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        return set()
    return _forms(value) | {f"{value:.3g}"}


def _at(text: str, form: str) -> str | None:
    """The text around ``form`` printed as a number of its own in ``text``, or None."""
    m = re.search(rf"(?<![\w.]){re.escape(form)}(?![\w])", text)
    return None if m is None else text[max(0, m.start() - 90):m.end() + 30]


def _found(text: str, form: str) -> bool:
    return _at(text, form) is not None


class Reader:
    """One student: what they sent, and every response they read, with the lab it is of (None: any)."""

    def __init__(self, name: str, client: Any):
        self.name, self.client = name, client
        self.read: list[tuple[str, str | None, str]] = []
        self.sent: set[str] = set()
        self.sessions: dict[str, str] = {}

    def get(self, path: str, lab: str | None = None, **kw: Any) -> Any:
        r = self.client.get(path, **kw)
        self._keep(f"GET {path}", lab, r)
        return r

    def post(self, path: str, body: Any, lab: str | None = None) -> Any:
        r = self.client.post(path, json=body)
        self._keep(f"POST {path}", lab, r)
        return r

    def _keep(self, where: str, lab: str | None, r: Any) -> None:
        body = r.json() if r.headers.get("content-type", "").startswith("application/json") else None
        if isinstance(body, dict) and isinstance(body.get("data"), list) and lab is None:
            # A list of sessions or submissions: each item is of its own lab (another lab's bench shows what
            # this one randomises, a default encoder of 1024 lines, in the open).
            for i, item in enumerate(body["data"]):
                self.read.append((f"{where} [{i}]", item.get("lab") if isinstance(item, dict) else None,
                                  json.dumps(item, ensure_ascii=False)))
            return
        self.read.append((where, lab, r.text))


@pytest.fixture(scope="module")
def scan(live_server):
    live = live_server
    course = "leaks"
    _, teacher = live.user_client("instructor", course, "teacher")
    readers = []
    for which in STUDENTS:
        name, client = live.user_client("student", course, which)
        readers.append(Reader(name, client))
    future = (datetime.now(UTC) + timedelta(days=30)).isoformat()
    sheets = labs.builtin_sheets()
    for sheet in sheets:
        assert teacher.post(f"/labs/{sheet.id}/publish", json={"course": course, "deadline": future}).status_code == 200
    drawn = {r.name: {s.id: teacher.get(f"/labs/{s.id}/preview", params={"student": r.name}).json()["variant"]
                      for s in sheets} for r in readers}
    key = live.settings.variants_key
    submitted: list[tuple[Reader, str, str, str]] = []
    for sheet in sheets:
        ref = _reference(sheet.id)
        for reader, which in zip(readers, STUDENTS):
            source = H.server_source(live, sheet.id, reader.name)
            assert labs.draw_variant(sheet, reader.name, source) == drawn[reader.name][sheet.id]
            reader.get(f"/labs/{sheet.id}", lab=sheet.id)
            r = reader.post("/sessions", {"rig": sheet.rig, "lab": sheet.id}, lab=sheet.id)
            assert r.status_code == 201, r.text
            reader.sessions[sheet.id] = r.json()["id"]
            for task in sheet.tasks:
                if task.kind == "recording":
                    answers = _windows(reader, sheet.id, which)
                else:
                    good = ref.answer(task.id, reader.name, source)
                    answers = [good if which == "ref" else _wrong(task, good, which)]
                for answer in answers:
                    reader.sent |= _numbers(answer)
                    r = reader.post(f"/labs/{sheet.id}/tasks/{task.id}/submissions", answer, lab=sheet.id)
                    assert r.status_code in (202, 422), r.text
                    if r.status_code == 202:
                        jobs.grade_submission(live.app.state.db, r.json()["id"], "leak-scan", key=key)
                        submitted.append((reader, sheet.id, task.id, r.json()["id"]))
    yield {"live": live, "teacher": teacher, "readers": readers, "drawn": drawn, "submitted": submitted,
           "sheets": sheets, "course": course}
    teacher.close()
    for r in readers:
        r.client.close()


def _windows(reader: Reader, lab_id: str, which: str) -> list[dict[str, Any]]:
    """A recording task's answers: a window of the student's own lab session around the tap (the reference),
    one before it (nothing rings) and one too short (a format error)."""
    sid = reader.sessions[lab_id]
    assert reader.client.patch(f"/sessions/{sid}", json={"setup": TAP, "action": "run"}).status_code == 200
    deadline = time.monotonic() + 30
    while reader.client.get(f"/sessions/{sid}").json()["samples"] < 4000 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert reader.client.patch(f"/sessions/{sid}", json={"action": "stop"}).status_code == 200
    if which == "ref":
        return [{"session_id": sid, "from_index": 200, "to_index": 3000}]
    if which == "low":
        return [{"session_id": sid, "from_index": 3000, "to_index": 3900}]  # long after the ring died out
    return [{"session_id": sid, "from_index": 200, "to_index": 210}]


def _read_everything(reader: Reader, scan: dict[str, Any]) -> list[tuple[str, str | None, str]]:
    start = len(reader.read)
    reader.get("/labs")
    reader.get("/openapi.json")
    reader.get(f"/courses/{scan['course']}/gradebook")
    reader.get(f"/courses/{scan['course']}/gradebook", params={"format": "csv"})
    reader.get(f"/courses/{scan['course']}/students/{reader.name}/submissions")
    reader.get("/sessions")
    for lab_id, sid in reader.sessions.items():
        reader.get(f"/labs/{lab_id}", lab=lab_id)
        reader.get(f"/sessions/{sid}", lab=lab_id)
        csv = reader.client.get(f"/sessions/{sid}/recording.csv").text
        reader.read.append((f"GET /sessions/{sid}/recording.csv (preamble)", lab_id,
                            "\n".join(ln for ln in csv.splitlines() if ln.startswith("#"))))
        # The 3D view draws what scene_options makes of the session (a flywheel's radius from its inertia).
        session = scan["live"].app.state.live.sessions[sid]
        reader.read.append((f"3D view of {sid}", lab_id, repr(scene_options(session))))
    for who, lab_id, _, sid in scan["submitted"]:
        if who is reader:
            reader.get(f"/submissions/{sid}", lab=lab_id)
    return reader.read[start:]


def _leaks(reader: Reader, drawn: dict[str, dict[str, Any]], texts: list[tuple[str, str | None, str]]) -> list[str]:
    found = []
    for lab_id, values in drawn.items():
        for path, value in values.items():
            if isinstance(value, bool) or not isinstance(value, int | float) or path in MEASURABLE:
                continue
            for form in _forms(value) - reader.sent:
                for where, lab, text in texts:
                    hit = _at(text, form) if lab in (None, lab_id) else None
                    if hit is not None:
                        found.append(f"{reader.name}: {lab_id} {path} = {value} as {form!r} in {where}: …{hit}…")
    return found


def test_nothing_drawn_for_a_student_is_in_what_they_read_before_the_deadline(scan):
    graded = [sid for *_, sid in scan["submitted"]]
    assert len(graded) >= 2 * sum(len(s.tasks) for s in scan["sheets"])  # most answers were graded
    leaks: list[str] = []
    for reader in scan["readers"]:
        texts = reader.read + _read_everything(reader, scan)
        leaks += _leaks(reader, scan["drawn"][reader.name], texts)
    assert not leaks, "\n".join(leaks[:40])


def test_after_the_deadline_the_grades_show_the_variant_where_the_sheet_shows_feedback(scan):
    teacher = scan["teacher"]
    past = (datetime.now(UTC) - timedelta(minutes=1)).isoformat()
    for sheet in scan["sheets"]:
        r = teacher.post(f"/labs/{sheet.id}/publish", json={"course": scan["course"], "deadline": past})
        assert r.status_code == 200, r.text
    missing = []
    for reader, lab_id, task_id, sid in scan["submitted"]:
        if labs.builtin_sheet(lab_id).task(task_id).feedback == "score_only":
            continue
        body = reader.get(f"/submissions/{sid}", lab=lab_id).json()
        if body["status"] != "graded":
            continue
        shown = (body.get("provenance") or {}).get("variant") or {}
        for path, value in scan["drawn"][reader.name][lab_id].items():
            node: Any = shown
            for part in path.split("."):
                node = node.get(part) if isinstance(node, dict) else None
            if node != value:
                missing.append(f"{reader.name}: {lab_id}/{task_id} {path} = {value}, shown {node}")
    assert not missing, "\n".join(missing[:20])


def test_a_lab_session_hides_every_drawn_setting_but_the_control_period():
    """The one exemption above is the product's only one: each built-in lab hides all it randomises but that."""
    for sheet in labs.builtin_sheets():
        randomised = {r.path for r in sheet.randomise}
        assert labs.hidden_paths(sheet) == randomised - MEASURABLE, sheet.id
