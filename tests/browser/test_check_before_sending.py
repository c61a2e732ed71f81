"""Issue 19, as a student works a lab: a typo costs no attempt, and the rig runs the task they chose.

Typing Kp "abc" and pressing Submit used to put the old Kp back in the field and spend an attempt grading it.
Now every form (answer numbers, a controller setup, a recording window, a controller's code) reads each field
by the server's own rule before it sends anything: the field is marked with its reason and nothing is filed,
which the test holds against the API (no request sent, the attempts unchanged, no submission listed).

Choosing a task puts its visible run on the student's lab rig (pid_tuning's speed step is a 2 rad/s step at
0.2 s; the rig's default is 10 rad/s at 0.5 s), and the task's setup form follows the rig, saying what differs
once the student edits it there. Screenshots go to out/browser/ (look at them).
"""

from __future__ import annotations

from collections.abc import Iterator

import httpx
import pytest

from app.bootstrap import DEMO_FILE

pytestmark = pytest.mark.browser

TIMEOUT_MS = 20_000


@pytest.fixture(scope="module")
def server(serve, tmp_path_factory) -> Iterator[object]:
    data = tmp_path_factory.mktemp("typo-data")
    with serve(data) as bench:
        bench.accounts = dict(line.split() for line in (data / DEMO_FILE).read_text().splitlines())
        yield bench


@pytest.fixture
def api(server) -> Iterator[httpx.Client]:
    token = httpx.post(f"{server.base_url}/api/v1/auth/token",
                       data={"username": "student", "password": server.accounts["student"]}).json()["access_token"]
    with httpx.Client(base_url=f"{server.base_url}/api/v1", headers={"Authorization": f"Bearer {token}"},
                      timeout=30) as client:
        yield client


@pytest.fixture
def student(browser, server):
    """The demo student's page, logged in; the POSTs of submissions it sends are kept in ``page.filed``."""
    context = browser.new_context(viewport={"width": 1400, "height": 1000})
    page = context.new_page()
    page.errors = []
    page.filed = []
    page.on("pageerror", lambda exc: page.errors.append(str(exc)))
    page.on("request", lambda r: page.filed.append(r.url) if r.method == "POST" and "/submissions" in r.url else None)
    page.goto(server.base_url + "/")
    page.wait_for_selector("#login-form", state="visible", timeout=TIMEOUT_MS)
    page.fill("input[name=username]", "student")
    page.fill("input[name=password]", server.accounts["student"])
    page.click("#login-form button[type=submit]")
    page.wait_for_selector("#nav a", timeout=TIMEOUT_MS)
    yield page
    context.close()


def open_lab(page, server, lab: str) -> None:
    page.goto(f"{server.base_url}/labs/{lab}")
    page.wait_for_function("() => window.__lab && window.__lab.ready", timeout=TIMEOUT_MS)


def attempts(api, lab: str) -> dict[str, int]:
    return {t["id"]: t["attempts_used"] for t in api.get(f"/labs/{lab}").json()["tasks"]}


def filed(api) -> int:
    return api.get("/courses/demo/students/student/submissions").json()["count"]


def submit_and_read(page, task: str) -> str:
    page.click(f"#task-{task} button[type=submit]")
    page.wait_for_selector(f"#task-{task} .submit-note.bad", timeout=TIMEOUT_MS)
    return page.inner_text(f"#task-{task} .submit-note")


def test_a_typo_in_any_form_is_marked_with_its_reason_and_nothing_is_sent(student, server, api, shots):
    page = student
    before = {lab: attempts(api, lab) for lab in ("pid_tuning", "system_id", "loadcell_calibration")}
    listed = filed(api)

    # The setup form: Kp "abc" stays as typed (it used to revert to the old Kp and grade that), marked "not a
    # number"; Ki out of the rig's declared range says the range, as the server would.
    open_lab(page, server, "pid_tuning")
    schema = next(t for t in api.get("/labs/pid_tuning").json()["tasks"] if t["id"] == "speed_step")
    ki = schema["submission_schema"]["properties"]["setup"]["x-settings"]["controller.pid.ki"]
    page.fill("#t-speed_step-controller-pid-kp", "abc")
    page.fill("#t-speed_step-controller-pid-ki", "-5")
    note = submit_and_read(page, "speed_step")
    assert "Not sent — no attempt spent" in note and "Kp: not a number" in note, note
    assert f"Ki: must be in [{ki['minimum']:g}, {ki['maximum']:g}]" in note, note
    assert page.input_value("#t-speed_step-controller-pid-kp") == "abc"
    rows = page.locator("#task-speed_step .field.invalid")
    assert rows.count() == 2
    assert rows.nth(0).locator(".why").inner_text() == "not a number"
    page.locator("#task-speed_step").scroll_into_view_if_needed()
    shots(page, "typo-setup-marked")

    # The code task: an empty controller is refused here; a syntax error is the sandbox's to find.
    page.fill("#t-speed_code-code", "   ")
    note = submit_and_read(page, "speed_code")
    assert "no attempt spent" in note and "must be the text of your controller" in note, note
    assert "bad" in page.get_attribute("#t-speed_code-code", "class")

    # Answer numbers: a typo and a blank, each marked under its field.
    open_lab(page, server, "system_id")
    page.fill("#t-motor-K", "1.2.3")
    note = submit_and_read(page, "motor")
    assert "Motor gain K: not a number" in note and "Time constant τ: missing" in note, note
    assert page.inner_text("#task-motor label[for=t-motor-K] .why") == "not a number"
    page.locator("#task-motor").scroll_into_view_if_needed()
    shots(page, "typo-answer-marked")

    # A recording window: From is no number, To comes before it.
    open_lab(page, server, "loadcell_calibration")
    page.fill("#t-tap-start", "abc")
    note = submit_and_read(page, "tap")
    assert "From: not a number" in note, note
    assert "bad" in page.get_attribute("#t-tap-start", "class")
    page.fill("#t-tap-start", "0.2")
    page.fill("#t-tap-end", "0.1")
    note = submit_and_read(page, "tap")
    assert "To: must be after From" in note or "To: only" in note, note

    # Nothing reached the server: no POST, no attempt spent on any task, no submission filed.
    assert page.filed == [], page.filed

    # The server holds the same line for what is sent without the page: a 422 naming the field, nothing spent.
    tap_session = page.evaluate("() => window.__lab.panel.session.id")
    for lab, task, answer, field in [
            ("pid_tuning", "speed_step", {"setup": {"controller": {"pid": {"kp": "abc"}}}}, "setup.controller.pid.kp"),
            ("pid_tuning", "speed_step", {"setup": {"controller": {"pid": {"ki": -5}}}}, "setup.controller.pid.ki"),
            ("pid_tuning", "speed_code", {"code": "  "}, "code"),
            ("system_id", "motor", {"K": "1.2.3", "tau": 1.0}, "K"),
            ("loadcell_calibration", "tap", {"session_id": tap_session, "from_index": "abc", "to_index": 5},
             "from_index")]:
        r = api.post(f"/labs/{lab}/tasks/{task}/submissions", json=answer)
        assert r.status_code == 422, r.text
        assert r.json()["error"]["code"] == "submission_format" and r.json()["error"]["field"] == field, r.json()
    assert {lab: attempts(api, lab) for lab in before} == before
    assert filed(api) == listed
    assert not page.errors, page.errors


def test_choosing_a_task_puts_the_rig_at_its_run_and_the_form_follows_the_rig(student, server, api, shots):
    page = student
    open_lab(page, server, "pid_tuning")
    session_id = page.evaluate("() => window.__lab.panel.session.id")
    setup = api.get(f"/sessions/{session_id}").json()["setup"]
    # The new lab rig opened on the first task's run, the 2 rad/s step at 0.2 s, not the rig's 10 rad/s at 0.5 s.
    assert setup["reference"]["kind"] == "step"
    assert setup["reference"]["amplitude"] == 2.0 and setup["reference"]["start_s"] == 0.2
    assert "your rig runs it ✓" in page.inner_text("#task-speed_step .task-run")

    # Choosing the position step: the rig's loop and reference follow; the speed step's line says what differs.
    page.click("#task-position_step .put-run")
    page.wait_for_function("() => window.__lab.panel.session.setup.controller.loop === 'position'",
                           timeout=TIMEOUT_MS)
    setup = api.get(f"/sessions/{session_id}").json()["setup"]
    assert setup["controller"]["loop"] == "position" and setup["reference"]["amplitude"] == 1.0
    assert "your rig runs it ✓" in page.inner_text("#task-position_step .task-run")
    assert "your rig differs" in page.inner_text("#task-speed_step .task-run")
    page.click("#task-speed_step .put-run")
    page.wait_for_function("() => window.__lab.panel.session.setup.controller.loop === 'velocity'",
                           timeout=TIMEOUT_MS)
    assert api.get(f"/sessions/{session_id}").json()["setup"]["reference"]["amplitude"] == 2.0
    assert "speed step" in page.inner_text("#rig-task")

    # The form follows the rig's gains until the student edits it; then it says what differs and copies back.
    kp = "#t-speed_step-controller-pid-kp"
    page.fill("#rig-controller-pid-kp", "3")
    page.press("#rig-controller-pid-kp", "Enter")
    page.wait_for_function("(sel) => document.querySelector(sel).value === '3'", arg=kp, timeout=TIMEOUT_MS)
    assert page.inner_text("#task-speed_step .rig-diff") == "Same as your rig."
    page.fill(kp, "4")
    page.fill("#rig-controller-pid-kp", "5")
    page.press("#rig-controller-pid-kp", "Enter")
    page.wait_for_function("() => window.__lab.panel.values()['controller.pid.kp'] === 5", timeout=TIMEOUT_MS)
    page.wait_for_function("(sel) => document.querySelector(sel).textContent.includes('your rig: 5')",
                           arg="#task-speed_step .rig-diff", timeout=TIMEOUT_MS)
    assert page.input_value(kp) == "4"
    assert "Kp 4 (your rig: 5" in page.inner_text("#task-speed_step .rig-diff")
    page.locator("#task-speed_step").scroll_into_view_if_needed()
    shots(page, "task-run-and-form-differs")
    page.click("#task-speed_step .copy")
    assert page.input_value(kp) == "5"
    assert page.inner_text("#task-speed_step .rig-diff") == "Same as your rig."
    assert page.evaluate("() => window.__lab.tasks.get('speed_step').answer.value()")["setup"]["controller"]["pid"][
        "kp"] == 5
    assert not page.errors, page.errors


def test_every_built_in_tasks_run_is_taken_by_a_lab_session_of_its_lab(api):
    """What the page puts on the rig for a task is the server's to refuse (a locked path, a value out of range):
    every built-in task's run must be one a lab session of its lab takes."""
    tried = []
    for lab in (entry["id"] for entry in api.get("/labs").json()["data"]):
        detail = api.get(f"/labs/{lab}").json()
        runs = [t for t in detail["tasks"] if t["bench"]]
        if not runs:
            continue
        session = api.post("/sessions", json={"rig": detail["rig"], "lab": lab, "name": "runs"}).json()
        try:
            for task in runs:
                r = api.patch(f"/sessions/{session['id']}", json={"setup": task["bench"]["setup"], "action": "reset"})
                assert r.status_code == 200, (lab, task["id"], r.text)
                tried.append(f"{lab}/{task['id']}")
        finally:
            api.delete(f"/sessions/{session['id']}")
    assert {"pid_tuning/speed_step", "nonlinear/afc", "load_emulation/inertia"} <= set(tried), tried
