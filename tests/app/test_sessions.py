"""The sessions resource: create, read, change, run/stop/reset, delete, limits and faults."""

from __future__ import annotations

import pytest

from sim.rigs import RIGS

SERVER_SETTINGS = {"max_live_per_student": 2, "max_sessions_per_student": 6}
# Every valid fractional setup stays bounded (the ranges see to it); a shaft this stiff on a load this light
# rings at ω·dt ≈ 3.2 at 100 µs, past where the LV trajectory's RK4 step is stable, and the emulation diverges.
DIVERGING = {"rig": "dynamic", "setup": {"load": {"kind": "backlash", "backlash": {
    "stiffness_nm_per_rad": 1.0e6, "inertia_kg_m2": 1.0e-3, "backlash_rad": 0.0}}}}
SANE = {"setup": {"load": {"backlash": {"stiffness_nm_per_rad": 50.0}}}}


@pytest.fixture
def student(live_server):
    _, c = live_server.user_client()
    yield c
    for s in c.get("/sessions").json()["data"]:
        c.delete(f"/sessions/{s['id']}")
    c.close()


def test_create_defaults_and_read_back(student):
    r = student.post("/sessions", json={"rig": "fractional", "name": "bench 1"})
    assert r.status_code == 201, r.text
    s = r.json()
    assert s["status"] == "stopped" and s["samples"] == 0 and s["rig"] == "fractional"
    setup = s["setup"]
    assert s["sample_period_s"] == setup["rig"]["sample_period_s"] == 1e-3
    assert setup["controller"]["kind"] == "pid" and setup["controller"]["loop"] == "velocity"
    assert {"kp", "ki", "kd", "derivative_filter_rad_s"} <= set(setup["controller"]["pid"])
    assert setup["reference"]["kind"] == "step" and setup["rig"]["brake"]["mode"] in ("physical", "emulated")
    assert s["units"]["velocity"] == "rad/s" and s["units"]["brake_torque"] == "N·m"
    assert s["units"]["reference"] == "rad/s" and s["units"]["afc.theta1"] == "V"
    assert set(s) >= {"id", "rig", "status", "message", "created_at", "sample_period_s", "setup", "samples"}
    assert student.get(f"/sessions/{s['id']}").json()["name"] == "bench 1"
    listed = student.get("/sessions").json()
    assert listed["count"] == len(listed["data"]) >= 1


def test_patch_merges_sections_and_keeps_the_rest(student):
    sid = student.post("/sessions", json={"rig": "fractional",
                                          "setup": {"controller": {"pid": {"kp": 5.0}}}}).json()["id"]
    r = student.patch(f"/sessions/{sid}", json={"setup": {
        "controller": {"pid": {"ki": 0.5}}, "reference": {"kind": "sine", "amplitude": 3.0, "omega_rad_s": 6.28},
        "rig": {"brake": {"mode": "physical"}, "daq": {"enabled": False}, "tach": {"noise_rad_per_s": 0.0},
                "sample_period_s": 5e-4}}})
    assert r.status_code == 200, r.text
    s = r.json()["setup"]
    assert s["controller"]["pid"]["kp"] == 5.0 and s["controller"]["pid"]["ki"] == 0.5
    assert s["reference"]["kind"] == "sine" and s["reference"]["amplitude"] == 3.0
    assert s["rig"]["brake"]["mode"] == "physical" and s["rig"]["daq"]["enabled"] is False
    assert r.json()["sample_period_s"] == 5e-4
    bad = student.patch(f"/sessions/{sid}", json={"setup": {"controller": {"kind": "fuzzy"}}})
    assert bad.status_code == 422 and bad.json()["error"]["field"] == "controller.kind"
    assert student.get(f"/sessions/{sid}").json()["setup"]["controller"]["kind"] == "pid"


def test_patch_takes_settings_by_their_dotted_paths_as_the_page_sends_them(student):
    sid = student.post("/sessions", json={"rig": "fractional"}).json()["id"]
    r = student.patch(f"/sessions/{sid}", json={"setup": {"controller.pid.kp": 7.5, "reference.amplitude": 2.0}})
    assert r.status_code == 200, r.text
    s = r.json()["setup"]
    assert s["controller"]["pid"]["kp"] == 7.5 and s["reference"]["amplitude"] == 2.0
    defaults = {r["rig"]: r["defaults"] for r in student.get("/rigs").json()["data"]}["fractional"]
    assert s["controller"]["pid"]["ki"] == defaults["controller"]["pid"]["ki"]  # the rest is kept
    bad = student.patch(f"/sessions/{sid}", json={"setup": {"controller.pid.kp": -1.0}})
    assert bad.status_code == 422 and bad.json()["error"]["field"] == "controller.pid.kp"
    # A path no rig declares, and one given twice (dotted and nested): each a 422 naming it, nothing applied.
    typo = student.patch(f"/sessions/{sid}", json={"setup": {"controller.pid.kpp": 1.0}})
    assert typo.status_code == 422 and "controller.pid.kpp" in typo.text, typo.text
    both = student.patch(f"/sessions/{sid}", json={"setup": {"controller.pid.kp": 1.0,
                                                              "controller": {"pid": {"kp": 2.0}}}})
    assert both.status_code == 422 and "controller.pid.kp" in both.text, both.text
    assert student.get(f"/sessions/{sid}").json()["setup"]["controller"]["pid"]["kp"] == 7.5


def test_run_stop_keeps_the_data_and_reset_restarts_time(student, wait_for):
    sid = student.post("/sessions", json={"rig": "fractional", "run": True, "recording": True}).json()["id"]
    assert student.get(f"/sessions/{sid}").json()["status"] == "running"
    wait_for(lambda: student.get(f"/sessions/{sid}").json()["samples"] >= 300)
    stopped = student.patch(f"/sessions/{sid}", json={"action": "stop"}).json()
    assert stopped["status"] == "stopped"
    kept = stopped["samples"]
    assert kept >= 300
    assert student.get(f"/sessions/{sid}").json()["samples"] == kept
    lines = student.get(f"/sessions/{sid}/recording.csv").text.splitlines()
    assert len([ln for ln in lines if not ln.startswith("#")]) == kept + 1
    latest = student.get(f"/sessions/{sid}/latest").json()
    assert latest["index"] == kept - 1 and latest["sample"]["t"] == pytest.approx((kept - 1) * 1e-3)
    # Run again: time goes on from where it stopped, the index continues.
    student.patch(f"/sessions/{sid}", json={"action": "run"})
    wait_for(lambda: student.get(f"/sessions/{sid}").json()["samples"] >= kept + 100)
    r = student.patch(f"/sessions/{sid}", json={"action": "reset"}).json()
    assert r["status"] == "running"
    wait_for(lambda: student.get(f"/sessions/{sid}/latest").json()["sample"]["t"] < 0.5)
    student.patch(f"/sessions/{sid}", json={"action": "stop"})


def test_two_live_rigs_a_student(student):
    ids = [student.post("/sessions", json={"rig": "fractional", "run": True}).json()["id"] for _ in range(2)]
    third = student.post("/sessions", json={"rig": "fractional"}).json()["id"]
    r = student.patch(f"/sessions/{third}", json={"action": "run"})
    assert r.status_code == 409, r.text
    assert r.json()["error"]["code"] == "limit" and r.json()["error"]["field"] == "action"
    refused = student.post("/sessions", json={"rig": "fractional", "run": True})
    assert refused.status_code == 409
    assert student.get(f"/sessions/{third}").json()["status"] == "stopped"
    student.patch(f"/sessions/{ids[0]}", json={"action": "stop"})
    assert student.patch(f"/sessions/{third}", json={"action": "run"}).json()["status"] == "running"


def test_diverging_session_is_stopped_with_a_message_and_the_other_keeps_running(student, wait_for):
    good = student.post("/sessions", json={"rig": "fractional", "run": True}).json()["id"]
    bad = student.post("/sessions", json={"run": True, "recording": True, **DIVERGING}).json()["id"]
    faulted = wait_for(lambda: (s := student.get(f"/sessions/{bad}").json())["status"] == "faulted" and s)
    assert "diverged" in faulted["message"] and "t = " in faulted["message"]
    before = student.get(f"/sessions/{good}").json()
    assert before["status"] == "running"
    wait_for(lambda: student.get(f"/sessions/{good}").json()["samples"] > before["samples"] + 200)
    # What was recorded before the fault is kept, every value finite.
    csv = student.get(f"/sessions/{bad}/recording.csv").text.splitlines()
    rows = [ln for ln in csv if not ln.startswith("#")][1:]
    assert len(rows) == faulted["samples"] > 100
    assert not any("nan" in ln or "inf" in ln for ln in rows)
    # A faulted rig runs again (from rest) once the load is sane.
    r = student.patch(f"/sessions/{bad}", json={**SANE, "action": "run"})
    assert r.json()["status"] == "running"
    student.patch(f"/sessions/{bad}", json={"action": "stop"})


def test_changing_the_sample_period_of_a_running_rig(student, wait_for):
    sid = student.post("/sessions", json={"rig": "fractional", "run": True, "recording": True}).json()["id"]
    wait_for(lambda: student.get(f"/sessions/{sid}").json()["samples"] >= 200)
    r = student.patch(f"/sessions/{sid}", json={"setup": {"rig": {"sample_period_s": 5e-4}}}).json()
    assert r["status"] == "running" and r["sample_period_s"] == 5e-4
    at = r["samples"]
    wait_for(lambda: student.get(f"/sessions/{sid}").json()["samples"] >= at + 400)
    student.patch(f"/sessions/{sid}", json={"action": "stop"})
    rows = [ln.split(",") for ln in student.get(f"/sessions/{sid}/recording.csv").text.splitlines()
            if not ln.startswith("#")][1:]
    t = [float(r[2]) for r in rows]  # index, segment, t, …
    steps = {round(b - a, 6) for a, b in zip(t, t[1:])}
    assert steps == {0.001, 0.0005}


def test_a_student_keeps_a_bounded_number_of_sessions(student):
    made = [student.post("/sessions", json={"rig": "fractional"}) for _ in range(7)]
    assert [r.status_code for r in made][:6] == [201] * 6
    assert made[6].status_code == 409 and made[6].json()["error"]["code"] == "limit"


def test_delete_removes_session_and_recording(student, live_server):
    sid = student.post("/sessions", json={"rig": "fractional", "run": True}).json()["id"]
    folder = live_server.settings.recordings_dir / sid
    assert folder.is_dir()
    assert student.delete(f"/sessions/{sid}").status_code == 204
    assert student.get(f"/sessions/{sid}").status_code == 404
    assert not folder.exists()


def test_rigs_lists_schema_and_defaults(student):
    rigs = {r["rig"]: r for r in student.get("/rigs").json()["data"]}
    frac = rigs["fractional"]
    assert "omega" in frac["columns"]
    assert frac["defaults"]["rig"]["sample_period_s"] == 1e-3
    kp = frac["setup_schema"]["properties"]["controller"]["properties"]["pid"]["properties"]["kp"]
    assert kp["minimum"] == 0 and kp["maximum"] == 1000 and kp["x-unit"] == "V/(rad/s)"
    dyn = rigs["dynamic"]
    assert "shaft_torque" in dyn["columns"]
    # Every rig has the short name the pages show (the menu, a new session's name), shorter than its title.
    assert set(RIGS) == set(rigs)
    for rig in rigs.values():
        assert rig["name"] == RIGS[rig["rig"]].short_name and len(rig["name"]) <= 20 < len(rig["title"])
    assert dyn["defaults"]["rig"]["sample_period_s"] == 1e-4 and dyn["defaults"]["controller"]["kind"] == "lv"
    assert dyn["defaults"]["load"]["inertia"]["inertia_kg_m2"] == 0.08


def test_dynamic_rig_runs_its_own_columns_at_10_khz(student, wait_for):
    r = student.post("/sessions", json={"rig": "dynamic", "run": True, "recording": True,
                                        "setup": {"load": {"kind": "backlash", "backlash": {"backlash_rad": 0.05}}}})
    assert r.status_code == 201, r.text
    s = r.json()
    assert s["rig"] == "dynamic" and s["sample_period_s"] == 1e-4
    assert s["setup"]["load"]["backlash"]["backlash_rad"] == 0.05
    assert s["units"]["shaft_torque"] == "N·m"
    wait_for(lambda: student.get(f"/sessions/{s['id']}").json()["samples"] >= 5000)
    latest = student.get(f"/sessions/{s['id']}/latest").json()["sample"]
    assert {"velocity", "drive_torque", "load_torque", "gap"} <= set(latest)
    stopped = student.patch(f"/sessions/{s['id']}", json={"action": "stop"}).json()
    header = student.get(f"/sessions/{s['id']}/recording.csv").text.splitlines()
    names = next(line for line in header if not line.startswith("#"))
    assert names.startswith("index,segment,t [s],drive_torque [N·m]")
    assert len([ln for ln in header if not ln.startswith("#")]) == stopped["samples"] + 1
    bad = student.patch(f"/sessions/{s['id']}", json={"setup": {"load": {"kind": "stiction",
                                                                         "stiction": {"coulomb_torque_nm": 99}}}})
    assert bad.status_code == 422 and bad.json()["error"]["field"] == "load.stiction.coulomb_torque_nm"
    bad = student.patch(f"/sessions/{s['id']}", json={"setup": {"controller": {"kp": 1}}})
    assert bad.status_code == 422 and bad.json()["error"]["field"] == "controller.kp"


def test_a_setup_of_the_other_rig_is_a_409_that_says_whose_it_is(student):
    # The document admits either rig's setup in a PATCH: the session's rig, not the request's form, refuses it.
    sid = student.post("/sessions", json={"rig": "fractional"}).json()["id"]
    r = student.patch(f"/sessions/{sid}", json={"setup": {"controller": {"kind": "lv"}}})
    assert r.status_code == 409, r.text
    error = r.json()["error"]
    assert error["field"] == "controller.kind" and "dynamic rig" in error["message"], error
    assert student.get(f"/sessions/{sid}").json()["setup"]["controller"]["kind"] == "pid"
    # A value no rig takes is still the form's fault.
    assert student.patch(f"/sessions/{sid}", json={"setup": {"controller": {"kind": "fuzzy"}}}).status_code == 422
