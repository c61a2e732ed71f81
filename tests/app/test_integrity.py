"""Nothing changes on a refused PATCH; names are one line; the CSV preamble forges no cell (issue 9, 10–11)."""

from __future__ import annotations

import csv
import io
import json

import pytest

SERVER_SETTINGS = {"max_live_per_student": 1}
FORMULA_START = ("=", "+", "-", "@")


@pytest.fixture
def student(sqlite_server):
    _, c = sqlite_server.user_client()
    yield c
    for s in c.get("/sessions").json()["data"]:
        c.delete(f"/sessions/{s['id']}")
    c.close()


@pytest.mark.parametrize("bad", [{"setup": {"controller": {"pid": {"kp": "banana"}}}},
                                 {"setup": {"rig": {"sample_period_s": 1e-9}}}],
                         ids=["banana-gain", "too-fast"])
def test_a_rejected_patch_changes_nothing(student, bad):
    created = student.post("/sessions", json={"rig": "fractional", "name": "before"}).json()
    r = student.patch(f"/sessions/{created['id']}", json={"name": "after", **bad})
    assert r.status_code == 422, r.text
    now = student.get(f"/sessions/{created['id']}").json()
    assert now["name"] == "before"
    assert now["setup"] == created["setup"] and now["sample_period_s"] == created["sample_period_s"]


def test_a_patch_refused_by_the_run_limit_changes_nothing(student):
    first = student.post("/sessions", json={"rig": "fractional", "run": True}).json()
    second = student.post("/sessions", json={"rig": "fractional", "name": "kept"}).json()
    r = student.patch(f"/sessions/{second['id']}", json={"name": "renamed", "action": "run"})
    assert r.status_code == 409 and r.json()["error"]["field"] == "action"
    assert student.get(f"/sessions/{second['id']}").json()["name"] == "kept"
    assert student.get(f"/sessions/{first['id']}").json()["status"] == "running"


@pytest.mark.parametrize("name", ["two\nlines", "tab\there", "cr\r=1", "esc\x1b[31m", "nul\x00", "ls\u2028x"])
def test_session_names_are_one_line(student, name):
    r = student.post("/sessions", json={"rig": "fractional", "name": name})
    assert r.status_code == 422 and r.json()["error"]["field"] == "name", r.text
    sid = student.post("/sessions", json={"rig": "fractional", "name": "ok"}).json()["id"]
    r = student.patch(f"/sessions/{sid}", json={"name": name})
    assert r.status_code == 422 and r.json()["error"]["field"] == "name"
    assert student.get(f"/sessions/{sid}").json()["name"] == "ok"


def test_no_preamble_cell_starts_a_formula(student):
    evil = 'x",=HYPERLINK("http://evil.example","click"),+1,-2,@SUM(A1)'
    sid = student.post("/sessions", json={"rig": "fractional", "name": evil, "recording": True}).json()["id"]
    text = student.get(f"/sessions/{sid}/recording.csv").text
    preamble = [line for line in text.splitlines() if line.startswith("#")]
    assert preamble and evil.split(",")[0] in preamble[0]
    for row in csv.reader(io.StringIO("\n".join(preamble))):
        for cell in row:
            assert not cell.startswith(FORMULA_START), (cell, row)
    # The JSON in the preamble is still JSON.
    params = next(row for row in csv.reader(preamble) if row[0] == "# rig settings")
    assert isinstance(json.loads(params[1]), dict)
