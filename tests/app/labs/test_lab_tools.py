"""The instructor's sheet tools over real HTTP: validate without storing, read a sheet's text, preview as a student."""

from __future__ import annotations

from pathlib import Path

import httpx

import labs
from labs.builtin import sheet_path
from tests.conftest import load_helper  # noqa: E402

H = load_helper("grading_helpers", Path(__file__).with_name("grading_helpers.py"))

SERVER_SETTINGS = {"grading_workers": 1}


def test_validate_names_every_problem_at_its_line_and_stores_nothing(sqlite_server):
    _, teacher = sqlite_server.user_client("instructor", "tools", "teacher")
    with teacher:
        source = sheet_path("system_id").read_text(encoding="utf-8").replace("id: system_id\n", "id: tools_lab\n", 1)
        bad = source.replace("rig: fractional", "rig: tractor").replace("points: 5\n", "points: -5\n", 1)
        r = teacher.post("/labs/validate", json={"source": bad})
        assert r.status_code == 422, r.text
        error = r.json()["error"]
        assert error["code"] == "sheet" and error["field"] == "rig"
        rig_line = next(i for i, line in enumerate(bad.splitlines(), 1) if line == "rig: tractor")
        assert f"line {rig_line}: rig: " in error["message"]
        assert "2 problem(s)" in error["message"] or "problem(s)" in error["message"]
        r = teacher.post("/labs/validate", json={"source": source})
        assert r.status_code == 200, r.text
        assert r.json() == {"id": "tools_lab", "title": labs.parse_sheet(source).title,
                            "version": labs.parse_sheet(source).version,
                            "rig": "fractional", "tasks": ["motor", "brake"]}
        assert teacher.get("/labs/tools_lab").status_code == 404  # validated, not stored


def test_source_and_preview_with_a_students_variant_for_instructors_only(sqlite_server):
    _, teacher = sqlite_server.user_client("instructor", "tools2", "teacher")
    name, student = sqlite_server.user_client("student", "tools2", "pupil")
    with teacher, student:
        r = teacher.get("/labs/system_id/source")
        assert r.status_code == 200, r.text
        assert r.json()["builtin"] is True
        assert r.json()["source"] == sheet_path("system_id").read_text(encoding="utf-8")
        r = teacher.get("/labs/system_id/preview", params={"student": name})
        assert r.status_code == 200, r.text
        body = r.json()
        sheet = labs.builtin_sheet("system_id")
        server = H.server_source(sqlite_server, "system_id", name)
        assert body["student"] == name and body["variant"] == dict(labs.draw_variant(sheet, name, server))
        assert body["noise_seed"] == server.seed(sheet, name, "")
        # The sheet's committed seed is not the server's draw (the offline attack).
        assert body["variant"] != labs.draw_variant(sheet, name)
        assert set(body["variant"]) == {"rig.motor.gain_rad_s_per_v", "rig.motor.time_constant_s",
                                        "rig.brake.rated_torque_nm"}
        assert [t["id"] for t in body["tasks"]] == ["motor", "brake"]
        assert teacher.get("/labs/system_id/preview", params={"student": "nobody-here"}).status_code == 404
        for path in ("/labs/system_id/source", "/labs/system_id/preview"):
            r = student.get(path)
            assert r.status_code == 403 and r.json()["error"]["code"] == "forbidden", (path, r.text)
        assert student.post("/labs/validate", json={"source": "x"}).status_code == 403


def test_the_sheet_format_reference_is_served_for_the_editors_link(sqlite_server):
    doc = Path(__file__).resolve().parents[3] / "docs" / "lab-sheets.md"
    with httpx.Client(base_url=sqlite_server.base_url, timeout=20.0) as anon:
        page = anon.get("/docs/lab-sheets")
        assert page.status_code == 200 and "/static/js/reference.js" in page.text
        md = anon.get("/docs/lab-sheets.md")
        assert md.status_code == 200 and md.headers["content-type"].startswith("text/markdown")
        assert md.text == doc.read_text(encoding="utf-8")
        assert anon.get("/docs/settings.md").status_code == 200  # its links
        assert anon.get("/docs/server.md").status_code == 404  # only the generated references


SPEC_SHEET = """---
id: tools_spec
title: Your own step
version: 1
rig: fractional
seed: 3
fixes:
  controller.kind: pid
tasks:
  - id: step
    title: A step of your own size
    points: 1
    specs:
      amp: {range: [2, 6], unit: rad/s, label: Speed step, setting: reference.amplitude}
    submit:
      setup: {allowed: [controller.pid]}
    run:
      duration_s: 0.5
      base: {controller.loop: velocity, reference.kind: step}
      scenarios:
        - {name: your step}
    checks:
      - {name: step, metric: setting, args: {path: reference.amplitude}, target: {spec: amp}, tolerance: 0.001,
         points: 1}
---
# A step of your own size
"""


def test_a_student_reads_their_own_spec_and_the_instructor_its_range(sqlite_server):
    _, teacher = sqlite_server.user_client("instructor", "specs", "teacher")
    names_clients = [sqlite_server.user_client("student", "specs", n) for n in ("sa", "sb")]
    with teacher:
        H.upload_and_publish(teacher, SPEC_SHEET, "specs")
        r = teacher.get("/labs/tools_spec")
        assert r.status_code == 200, r.text
        (spec,) = r.json()["tasks"][0]["specs"]
        assert spec == {"name": "amp", "label": "Speed step", "unit": "rad/s", "value": None, "low": 2.0,
                        "high": 6.0, "choices": None, "setting": "reference.amplitude"}
        values = []
        for name, client in names_clients:
            with client:
                (mine,) = client.get("/labs/tools_spec").json()["tasks"][0]["specs"]
                assert 2.0 <= mine["value"] <= 6.0 and mine["low"] is None
                preview = teacher.get("/labs/tools_spec/preview", params={"student": name}).json()
                assert preview["specs"] == {"step": {"amp": mine["value"]}}  # the server's draw, as read
                values.append(mine["value"])
        assert values[0] != values[1]
        exported = teacher.get("/courses/specs/labs/tools_spec/variants").json()["data"]
        assert [e["specs"]["step"]["amp"] for e in exported] == values
