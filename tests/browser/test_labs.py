"""Labs in the browser, as an instructor and a student meet them, on one real server.

The instructor publishes a lab (a sheet written from the page's template:
an error shown at its line, fixed, previewed as a chosen student, published
with a deadline); a student works built-in labs beside their own rig
(an answer task, with a format error that costs no attempt first, and a
controller-setup task whose grade is plotted against its envelope); the
gradebook shows the grade and exports it as CSV. Screenshots go to
out/browser/ (look at them).
"""

from __future__ import annotations

import csv
import io
import urllib.parse
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

import labs
from app.bootstrap import DEMO_FILE

pytestmark = pytest.mark.browser

TIMEOUT_MS = 20_000
#: The system_id motor task as its sheet declares it: what the page must say of its attempts and checks.
MOTOR = labs.builtin_sheet("system_id").task("motor")
#: A grade waits for a worker process (its first run compiles the rig's kernels).
GRADE_MS = 120_000


@pytest.fixture(scope="module")
def lab_server(serve, tmp_path_factory) -> Iterator[object]:
    data = tmp_path_factory.mktemp("labs-data")
    with serve(data) as bench:
        bench.accounts = dict(line.split() for line in (data / DEMO_FILE).read_text().splitlines())
        yield bench


def open_page(browser, width=1400, height=900):
    context = browser.new_context(viewport={"width": width, "height": height}, accept_downloads=True)
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    return context, page, errors


def log_in_at_bench(page, server, who: str) -> None:
    page.goto(server.base_url + "/")
    page.wait_for_selector("#login-form", state="visible", timeout=TIMEOUT_MS)
    page.fill("input[name=username]", who)
    page.fill("input[name=password]", server.accounts[who])
    page.click("#login-form button[type=submit]")
    page.wait_for_selector("#nav a", timeout=TIMEOUT_MS)


def api_client(server, who: str) -> httpx.Client:
    token = httpx.post(f"{server.base_url}/api/v1/auth/token",
                       data={"username": who, "password": server.accounts[who]}).json()["access_token"]
    return httpx.Client(base_url=f"{server.base_url}/api/v1", headers={"Authorization": f"Bearer {token}"},
                        timeout=30)


def line_of(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if needle in line)


def test_an_instructor_writes_validates_previews_and_publishes_a_lab(browser, lab_server, sheet_editor, shots):
    context, page, errors = open_page(browser)
    try:
        log_in_at_bench(page, lab_server, "instructor")
        # At / an instructor is offered the instructor page in the top bar.
        link = page.locator("#nav a:has-text('Instructor page')")
        assert link.count() == 1
        link.click()
        page.wait_for_function("() => window.__instructor && window.__instructor.ready", timeout=TIMEOUT_MS)
        assert page.url.endswith("/instructor#sheets")
        # The built-in labs are listed, published to the demo course.
        page.wait_for_selector("#sheet-table tr[data-lab=pid_tuning]", timeout=TIMEOUT_MS)
        assert "demo" in page.inner_text("#sheet-table tr[data-lab=pid_tuning]")

        # The page's template with an unknown rig: the error is shown at that line, in the list and the gutter.
        source = sheet_editor.text(page)
        bad = source.replace("rig: fractional", "rig: tractor")
        sheet_editor.type(page, bad)
        page.click("#validate")
        page.wait_for_selector("#issues li", timeout=TIMEOUT_MS)
        rig_line = line_of(bad, "rig: tractor")
        issues = page.inner_text("#issues")
        assert f"line {rig_line}" in issues and "rig" in issues, issues
        assert sheet_editor.marked_lines(page) == [rig_line]
        shots(page, "instructor-sheet-error-at-its-line")

        # Fixed: valid, saved, listed. (Its body has raw HTML and a script link: shown as text, not run.)
        source += '\n<img src=x onerror="window.__xss = 1"> and [a link](javascript:window.__xss=2)\n'
        sheet_editor.type(page, source)
        page.click("#validate")
        page.wait_for_function("() => document.getElementById('save-state').textContent.startsWith('Valid')",
                               timeout=TIMEOUT_MS)
        assert sheet_editor.marked_lines(page) == [] and page.locator("#issues li").count() == 0
        page.click("#save")
        page.wait_for_selector("#sheet-table tr[data-lab=my_lab]", timeout=TIMEOUT_MS)
        assert "Saved my_lab" in page.inner_text("#save-state")

        # Preview as the demo student: their own variant of the randomised gain.
        page.select_option("#preview-student", "student")
        page.click("#preview")
        page.wait_for_selector("#preview-box .lab-title", timeout=TIMEOUT_MS)
        preview = page.inner_text("#preview-box")
        assert "My lab" in preview and "student" in preview and "rig.motor.gain_rad_s_per_v" in preview, preview
        assert page.is_disabled("#p-gain-K")  # the task's form as the student gets it, not submittable
        assert '<img src=x onerror="window.__xss = 1">' in preview
        assert page.locator("#preview-box img, #preview-box a[href^=javascript]").count() == 0
        assert page.evaluate("() => window.__xss") is None
        # Named as the bench's form names it, with its unit, and by the path the sheet uses.
        line = page.inner_text("#preview-box .variant li:has(code.path:text-is('rig.motor.gain_rad_s_per_v'))")
        assert line.startswith("Motor gain K = ") and "(rad/s)/V" in line, line
        gain = float(line.split(" = ")[1].split()[0])
        assert 1.52 * 0.9 <= gain <= 1.52 * 1.1 and gain != 1.52, gain

        # Published with a deadline: the table says so, and the student sees it in their lab list.
        page.fill("#pub-deadline", "2031-06-30T17:00")
        page.click("#publish")
        page.wait_for_function("() => document.getElementById('publish-state').textContent.includes('Published my_lab')",
                               timeout=TIMEOUT_MS)
        page.wait_for_function("() => document.querySelector('#sheet-table tr[data-lab=my_lab]').textContent.includes('2031')",
                               timeout=TIMEOUT_MS)
        shots(page, "instructor-sheet-published", full_page=True)

        # Redrawn before its first submission: the chosen student's variant is drawn anew.
        page.once("dialog", lambda dialog: dialog.accept())
        page.click("#redraw")
        page.wait_for_function("() => document.getElementById('publish-state').textContent.includes('Redrew')",
                               timeout=TIMEOUT_MS)
        assert "Redrew demo's variants of my_lab" in page.inner_text("#publish-state")
        page.click("#preview")
        page.wait_for_function("(old) => { const text = document.getElementById('preview-box').innerText;"
                               " return text !== old && text.includes('rig.motor.gain_rad_s_per_v')"
                               " && document.querySelector('#preview-box .task') !== null; }", arg=preview,
                               timeout=TIMEOUT_MS)
        line = page.inner_text("#preview-box .variant li:has(code.path:text-is('rig.motor.gain_rad_s_per_v'))")
        redrawn = float(line.split(" = ")[1].split()[0])
        assert redrawn != gain and 1.52 * 0.9 <= redrawn <= 1.52 * 1.1, (gain, redrawn)
        shots(page, "instructor-variants-redrawn", full_page=True)
        # The export link: every student's variant as the server now draws it (what offline grading reads).
        exported = page.request.get(lab_server.base_url + page.get_attribute("#export-variants", "href")).json()
        mine = next(d for d in exported["data"] if d["student"] == "student")
        assert mine["variant"]["rig.motor.gain_rad_s_per_v"] == pytest.approx(redrawn, rel=1e-3)

        # A sheet from a file, and a built-in's text to start from (saved only as a copy under a new id).
        from labs.builtin import sheet_path

        page.set_input_files("#sheet-file", str(sheet_path("sampling")))
        page.wait_for_function("() => window.__instructor.sheets.editor.text().includes('id: sampling')",
                               timeout=TIMEOUT_MS)
        assert "sheet.md" in page.inner_text("#editing")
        page.select_option("#sheet-pick", "pid_tuning")
        page.wait_for_function("() => window.__instructor.sheets.editor.text().includes('id: pid_tuning')",
                               timeout=TIMEOUT_MS)
        assert sheet_editor.text(page) == sheet_path("pid_tuning").read_text(encoding="utf-8")
        page.click("#save")
        page.wait_for_function("() => document.getElementById('save-state').textContent.includes('built-in')",
                               timeout=TIMEOUT_MS)
        assert "change its id (line 2)" in page.inner_text("#save-state")
        with api_client(lab_server, "student") as student:
            mine = {lab["id"]: lab for lab in student.get("/labs").json()["data"]}
        assert "my_lab" in mine and mine["my_lab"]["publications"][0]["deadline"].startswith("2031-06-30")
        assert not errors, errors
    finally:
        context.close()


def test_a_student_works_labs_beside_the_rig_and_reads_the_feedback(browser, lab_server, shots):
    context, page, errors = open_page(browser)
    try:
        log_in_at_bench(page, lab_server, "student")
        assert page.locator("#nav a:has-text('Instructor page')").count() == 0
        page.click("#nav a:has-text('Labs')")
        page.wait_for_function("() => window.__labs && window.__labs.ready", timeout=TIMEOUT_MS)
        assert page.locator(".lab-item[data-lab=system_id]").count() == 1
        page.click(".lab-item[data-lab=system_id] a")
        page.wait_for_function("() => window.__lab && window.__lab.ready", timeout=TIMEOUT_MS)

        # The sheet is rendered Markdown; the student's own rig for the lab is beside it, its fixed settings greyed.
        assert page.locator("#sheet .sheet-body h1").inner_text() == "System identification"
        assert page.locator("#sheet .sheet-body code").count() >= 1
        fixed = page.locator("#settings .field.fixed")
        assert fixed.count() >= 1
        assert page.is_disabled("#rig-rig-sample_period_s")
        # The sheet names what it fixes as the bench's form does, with its unit (the path in the tooltip).
        assert "Control period = 0.001 s" in page.inner_text("#sheet .variant")
        # The student's own (randomised) parameters are locked too, and not given away by the form.
        assert page.is_disabled("#rig-rig-motor-gain_rad_s_per_v")
        assert page.input_value("#rig-rig-motor-gain_rad_s_per_v") == ""
        lab_session = page.evaluate("() => window.__lab.panel.session")
        assert lab_session["lab"] == "system_id"
        # The rig's charts beside the sheet are tall enough to read a step from (they were ~70 px strips).
        heights = page.eval_on_selector_all(".lab-plots .plot", "els => els.map(e => e.getBoundingClientRect().height)")
        assert heights and min(heights) >= 110, heights
        page.click("#run")
        page.wait_for_function("() => window.__lab.panel.session.status === 'running'", timeout=TIMEOUT_MS)

        task = "#task-motor"
        meta = page.inner_text(f"{task} .meta")
        n = MOTOR.attempts
        assert f"{n} of {n} attempts left" in meta and f"{MOTOR.cooldown_s:g} s between attempts" in meta, meta

        # A malformed answer (τ missing): a readable 422 that says no attempt was spent.
        page.fill("#t-motor-K", "1,5")  # a decimal comma reads as 1.5
        page.click(f"{task} button[type=submit]")
        page.wait_for_selector(f"{task} .submit-note.bad", timeout=TIMEOUT_MS)
        note = page.inner_text(f"{task} .submit-note")
        assert "no attempt spent" in note and "Time constant τ: missing" in note, note
        assert "bad" in page.get_attribute("#t-motor-tau", "class")
        assert f"{n} of {n} attempts left" in page.inner_text(f"{task} .meta")
        shots(page, "student-format-error")

        # A graded answer: each check's measured value and sentence; one attempt spent.
        page.fill("#t-motor-tau", "1.0")
        page.click(f"{task} button[type=submit]")
        page.wait_for_selector(f"{task} .feedback[data-status=graded] table.checks", timeout=GRADE_MS)
        rows = page.locator(f"{task} table.checks tbody tr")
        assert rows.count() == len(MOTOR.checks)
        text = page.inner_text(f"{task} .feedback")
        assert "of 10 points" in text, text
        names = page.eval_on_selector_all(f"{task} table.checks tbody td:nth-child(2)", "els => els.map(e => e.textContent)")
        assert names == [c.name for c in MOTOR.checks], names
        # A check against the rig's own K says its measure is kept back (the error would give K away).
        measured = page.eval_on_selector_all(f"{task} table.checks tbody td:nth-child(3)",
                                             "els => els.map(e => e.textContent)")
        assert "—" not in measured and "kept back" in measured, measured
        page.wait_for_function("([t, left]) => document.querySelector(t + ' .meta').textContent.includes(left)",
                               arg=[task, f"{n - 1} of {n} attempts left"], timeout=TIMEOUT_MS)
        shots(page, "student-answer-graded")

        # The brake task (version 3: its one verdict is the score's, so it is told at once): one check.
        page.fill("#t-brake-k_brake", "1.0")  # far off: no points, so the gradebook test's override is the best
        page.click("#task-brake button[type=submit]")
        page.wait_for_selector("#task-brake .feedback[data-status=graded] table.checks", timeout=GRADE_MS)
        assert "0 of 5 points" in page.inner_text("#task-brake .sub-status")
        assert page.locator("#task-brake table.checks tbody tr").count() == 1
        page.click("#stop")

        # A controller-setup task: the setup comes from the rig's form; the grade plots each run against its envelope.
        page.goto(lab_server.base_url + "/labs/pid_tuning")
        page.wait_for_function("() => window.__lab && window.__lab.ready", timeout=TIMEOUT_MS)
        for path in ("rig-sample_period_s", "rig-velocity_source", "controller-kind"):
            assert page.is_disabled(f"#rig-{path}"), path
        page.fill("#rig-controller-pid-kp", "2")
        page.press("#rig-controller-pid-kp", "Enter")
        page.wait_for_function("() => document.getElementById('apply-state').textContent.includes('Applied')",
                               timeout=TIMEOUT_MS)
        task = "#task-speed_step"
        # The student's own overshoot and rise time, on the task: what the sheet's text sends them to.
        spec_box = page.inner_text(f"{task} .specs")
        assert "Your specification" in spec_box and "Overshoot" in spec_box and "Rise time" in spec_box, spec_box
        page.click(f"{task} .copy")
        assert page.input_value("#t-speed_step-controller-pid-kp") == "2"
        page.click(f"{task} button[type=submit]")
        page.wait_for_selector(f"{task} .feedback[data-status=graded] .run-plot canvas", timeout=GRADE_MS)
        captions = page.eval_on_selector_all(f"{task} .run-plot figcaption", "els => els.map(e => e.textContent)")
        assert any("hidden" not in c and "2 rad/s" in c for c in captions), captions
        # The hidden scenarios' runs are not plotted before the deadline: a plot would show what they hide.
        assert not any("did not see" in c or "hidden" in c for c in captions), captions
        legend = page.eval_on_selector_all(f"{task} .run-plot:first-child .u-legend th",
                                           "els => els.map(e => e.textContent.trim())")
        assert "velocity" in legend and any(name.startswith("envelope") for name in legend), legend
        # Under each run, the control voltage it took (a saturated amplifier shows flat at its limit).
        volts = page.eval_on_selector_all(f"{task} .run-plot:first-child .run-control .u-legend th",
                                          "els => els.map(e => e.textContent.trim())")
        assert "control voltage u" in volts, volts
        assert page.locator(f"{task} table.checks tbody tr").count() >= 3
        page.locator(f"{task} .feedback").scroll_into_view_if_needed()
        shots(page, "student-setup-graded-with-envelope")

        # A task whose run picks its own controller (AFC) offers that controller's settings, whatever the bench runs.
        page.goto(lab_server.base_url + "/labs/nonlinear")
        page.wait_for_function("() => window.__lab && window.__lab.ready", timeout=TIMEOUT_MS)
        assert page.is_visible("#t-afc-controller-afc-omega_rad_s")
        assert page.is_visible("#t-smc-controller-smc-k")
        # Version 3: RC's and SPALC's references are the student's own (their spec, shown on the task), and
        # ACFC's plant model is theirs to set.
        assert "Reference frequency ω" in page.inner_text("#task-rc .specs [data-spec=omega]")
        assert "Reference amplitude A" in page.inner_text("#task-spalc .specs [data-spec=amplitude]")
        assert page.is_visible("#t-acfc-controller-plant_gain")

        # "Submit this recording window": a window of the lab session's own recording, named by sample index.
        page.goto(lab_server.base_url + "/labs/loadcell_calibration")
        page.wait_for_function("() => window.__lab && window.__lab.ready", timeout=TIMEOUT_MS)
        # Version 3 calibrates with dead weights: the hung mass is the student's to set beside the sheet.
        assert page.is_enabled("#rig-rig-calibration-mass_kg")
        # A task grades a window of the recording: the page says so, and the lab session records from its start.
        assert page.inner_text("#record") == "■ Stop recording"
        assert "grades a window of your recording" in page.inner_text("#record-state")
        page.click("#run")
        # The tap task asks for at least 0.15 s from 0.01 s on: 0.25 s of the sheet's 10 kHz.
        page.wait_for_function("() => window.__lab.panel.samples > 2500", timeout=TIMEOUT_MS)
        page.evaluate("() => window.__lab.panel.refreshRecordings()")
        page.wait_for_function("() => document.getElementById('record-state').textContent.includes("
                               "'Recording to disk at')", timeout=TIMEOUT_MS)
        page.locator("#record").scroll_into_view_if_needed()
        shots(page, "student-lab-recording")
        page.click("#stop")
        page.wait_for_function("() => window.__lab.panel.session.status === 'stopped'", timeout=TIMEOUT_MS)
        page.evaluate("() => window.__lab.panel.refreshRecordings()")
        task = "#task-tap"
        session_id = page.evaluate("() => window.__lab.panel.session.id")
        assert page.input_value("#t-tap-recording") == session_id
        page.click("#recordings li.current .submit-window")  # from the rig's recordings list
        assert page.input_value("#t-tap-recording") == session_id
        assert page.evaluate("() => document.activeElement.id") == "t-tap-start"
        page.click(f"{task} button:has-text('the whole recording')")
        dt = page.evaluate("() => window.__lab.panel.session.sample_period_s")
        page.fill("#t-tap-start", "0.01")
        answer = page.evaluate("() => window.__lab.tasks.get('tap').answer.value()")
        assert answer["session_id"] == session_id and answer["from_index"] == round(0.01 / dt), answer
        assert answer["to_index"] == page.evaluate("() => window.__lab.panel.sessions[0].samples"), answer
        page.click(f"{task} button[type=submit]")
        page.wait_for_function("(t) => { const f = document.querySelector(t + ' .feedback'); const n = document.querySelector(t + ' .submit-note');"
                               " return f.dataset.status === 'graded' || n.classList.contains('bad'); }", arg=task, timeout=GRADE_MS)
        note = page.inner_text(f"{task} .submit-note")
        assert "Graded" in note, note
        assert page.locator(f"{task} table.checks tbody tr").count() >= 1
        shots(page, "student-recording-window-graded")

        # On a tablet the sheet and the rig stack; nothing sticks out sideways.
        page.set_viewport_size({"width": 800, "height": 1100})
        page.wait_for_timeout(300)
        assert page.evaluate("() => document.documentElement.scrollWidth - window.innerWidth") <= 0
        sheet, rig = (page.eval_on_selector(sel, "e => e.getBoundingClientRect().top") for sel in (".sheet-col", ".rig-col"))
        assert rig > sheet
        shots(page, "student-lab-800")
        assert not errors, errors
    finally:
        context.close()


def test_an_instructor_adds_students_and_imports_a_csv_roster(browser, lab_server, shots):
    context, page, errors = open_page(browser)
    try:
        log_in_at_bench(page, lab_server, "instructor")
        page.goto(lab_server.base_url + "/instructor#roster")
        page.wait_for_function("() => window.__instructor && window.__instructor.ready", timeout=TIMEOUT_MS)
        page.fill("#new-username", "ada")
        page.fill("#new-password", "ada-password-1")
        page.click("#add-student button[type=submit]")
        page.wait_for_selector("#roster-table tr[data-user=ada]", timeout=TIMEOUT_MS)
        # A header line, a student with a password, one without (made up, shown once), a bad name, a taken name.
        page.fill("#roster-csv", "username,password\nbrian,brian-pass-22\ncleo\nnot a name,whatever1\nada,again-pass-3\n")
        page.click("#import")
        # Each row says how it went as it goes, and the line under the button how far the import is.
        page.wait_for_selector("#import-progress:has-text('done')", timeout=TIMEOUT_MS)
        page.wait_for_selector("#import-progress:has-text('2 of 4 added.')", timeout=TIMEOUT_MS)
        results = page.eval_on_selector_all("#import-result tbody tr", "rows => rows.map(r => [...r.cells].map(c => c.textContent))")
        by_name = {r[0]: r for r in results}
        assert by_name["brian"][2] == "added" and by_name["cleo"][2] == "added"
        made_up = by_name["cleo"][1]
        assert len(made_up) == 12
        assert by_name["not a name"][2].startswith("not added") and "already" in by_name["ada"][2]
        for name in ("brian", "cleo"):
            page.wait_for_selector(f"#roster-table tr[data-user={name}]", timeout=TIMEOUT_MS)
        href = page.get_attribute("#new-passwords", "href")
        assert "cleo" in urllib.parse.unquote(href) and made_up in urllib.parse.unquote(href)
        # The made-up password works.
        r = httpx.post(f"{lab_server.base_url}/api/v1/auth/token", data={"username": "cleo", "password": made_up})
        assert r.status_code == 200, r.text
        shots(page, "instructor-roster-import")
        # Leaving before the made-up passwords are downloaded: the page asks first (they are shown only here).
        asked: list[str] = []
        page.once("dialog", lambda d: (asked.append(d.type), d.dismiss()))
        page.close(run_before_unload=True)
        page.wait_for_timeout(500)
        assert asked == ["beforeunload"] and not page.is_closed()
        with page.expect_download():
            page.click("#new-passwords")
        # Brian forgot his password: a new one, shown once beside his name, and it is the one that works now.
        page.click("#roster-table tr[data-user=brian] button[data-action=password]")
        page.wait_for_selector("#roster-table tr[data-user=brian] .new-password code", timeout=TIMEOUT_MS)
        fresh = page.inner_text("#roster-table tr[data-user=brian] .new-password code")
        token = f"{lab_server.base_url}/api/v1/auth/token"
        assert httpx.post(token, data={"username": "brian", "password": "brian-pass-22"}).status_code == 401
        assert httpx.post(token, data={"username": "brian", "password": fresh}).status_code == 200
        # Cleo left the course: marked, not deleted, and she cannot log in.
        page.once("dialog", lambda d: d.accept())
        page.click("#roster-table tr[data-user=cleo] button[data-action=remove]")
        page.wait_for_selector("#roster-table tr.removed[data-user=cleo]", timeout=TIMEOUT_MS)
        assert "removed" in page.inner_text("#roster-table tr[data-user=cleo]")
        assert httpx.post(token, data={"username": "cleo", "password": made_up}).status_code == 401
        shots(page, "instructor-roster-reset-remove")
        assert not errors, errors
    finally:
        context.close()


def test_the_gradebook_shows_the_grade_and_exports_csv(browser, lab_server, shots):
    # The student's grade, made through the API, so this test stands by itself.
    with api_client(lab_server, "student") as student:
        sub = student.post("/labs/system_id/tasks/brake/submissions", json={"k_brake": 0.01}).json()
        assert sub["status"] in ("queued", "running", "graded"), sub
        pid = {"setup": {"controller": {"pid": {"kp": 4.0, "ki": 2.0, "kd": 0.0}}}}
        r = student.post("/labs/pid_tuning/tasks/position_step/submissions", json=pid)
        assert r.status_code == 202, r.text
    context, page, errors = open_page(browser)
    try:
        log_in_at_bench(page, lab_server, "instructor")
        page.goto(lab_server.base_url + "/instructor#gradebook")
        page.wait_for_function("() => window.__instructor && window.__instructor.ready", timeout=TIMEOUT_MS)
        cell = "#gradebook tr[data-student=student] td[data-key='system_id/brake']"
        for _ in range(60):
            page.wait_for_selector(cell, timeout=TIMEOUT_MS)
            if page.inner_text(cell) != "—":
                break
            page.wait_for_timeout(1000)
            page.click(".tabs button[data-tab=gradebook]")
        shown = page.inner_text(cell)
        assert shown != "—", shown
        assert "Average" in page.inner_text("#gradebook tfoot")
        # However many tasks scroll under it, the Total column stays in sight (it was off-screen at 1400 px).
        right = page.eval_on_selector("#gradebook thead th.total", "e => e.getBoundingClientRect().right")
        assert right <= page.viewport_size["width"], right

        # The distribution of the task's points, its checks, and the submission with an override.
        page.select_option("#dist-task", "system_id/brake")
        page.wait_for_selector("#dist-plot canvas", timeout=TIMEOUT_MS)
        page.wait_for_selector("#check-table tbody tr", timeout=TIMEOUT_MS)
        page.click(cell)
        page.wait_for_selector("#sub-box .sub-status", timeout=TIMEOUT_MS)
        assert "student" in page.inner_text("#sub-who")
        page.fill("#ov-points", "4.5")
        page.fill("#ov-reason", "Right method; the units were misread.")
        page.click("#override-form button[type=submit]")
        page.wait_for_function(f"() => document.querySelector(\"{cell}\").textContent === '4.5'", timeout=TIMEOUT_MS)
        page.wait_for_selector("#sub-box .sub-status:has-text('Right method')", timeout=TIMEOUT_MS)
        assert "4.5 of 5 points" in page.inner_text("#sub-box .sub-status")
        shots(page, "instructor-gradebook", full_page=True)

        # A run-graded submission opens with its plots against the envelope.
        run_cell = "#gradebook tr[data-student=student] td[data-key='pid_tuning/position_step']"
        for _ in range(60):
            if page.inner_text(run_cell) != "—":
                break
            page.wait_for_timeout(1000)
            page.click(".tabs button[data-tab=gradebook]")
        page.click(run_cell)
        page.wait_for_selector("#sub-box .run-plot canvas", timeout=TIMEOUT_MS)
        assert "pid_tuning / position_step" in page.inner_text("#sub-who")
        # The 1 rad step and the hidden three (another noise seed, 0.5 and 1.5 rad).
        assert page.locator("#sub-box .run-plot").count() == 4
        page.locator("#sub-box").scroll_into_view_if_needed()
        shots(page, "instructor-submission-with-plots")

        # The CSV export, parsed back: the overridden grade is in it.
        with page.expect_download() as download:
            page.click("#csv")
        rows = list(csv.reader(io.StringIO(Path(download.value.path()).read_text(encoding="utf-8"))))
        header, maxima, *students = rows
        col = header.index("system_id/brake")
        assert maxima[0] == "max_points" and float(maxima[col]) == 5
        student_row = next(r for r in students if r[0] == "student")
        assert float(student_row[col]) == pytest.approx(4.5)

        # The sessions tab names each session's owner.
        page.click(".tabs button[data-tab=sessions]")
        page.wait_for_selector("#sessions-table tbody tr", timeout=TIMEOUT_MS)
        owners = page.eval_on_selector_all("#sessions-table tbody tr td:first-child", "els => els.map(e => e.textContent)")
        assert "student" in owners, owners
        shots(page, "instructor-sessions")

        # Regrade all (after fixing a sheet): queued, and graded again to the same points.
        page.click(".tabs button[data-tab=sheets]")
        page.once("dialog", lambda d: d.accept())
        page.click("#sheet-table tr[data-lab=system_id] button:has-text('regrade all')")
        page.wait_for_selector("#messages .message.info:has-text('queued for regrading')", timeout=TIMEOUT_MS)
        assert "system_id" in page.inner_text("#messages")
        assert not errors, errors
    finally:
        context.close()


def test_a_lab_page_opened_without_a_login_asks_for_one_and_students_are_kept_off_the_instructor_page(
        browser, lab_server, shots):
    context, page, errors = open_page(browser, 1280, 800)
    try:
        page.goto(lab_server.base_url + "/labs/system_id")
        page.wait_for_selector("#login-form", state="visible", timeout=TIMEOUT_MS)
        assert page.is_hidden("#lab")
        page.fill("input[name=username]", "student")
        page.fill("input[name=password]", "not-the-password")
        page.click("#login-form button[type=submit]")
        page.wait_for_selector("#messages .message:has-text('Wrong user name or password')", timeout=TIMEOUT_MS)
        page.fill("input[name=password]", lab_server.accounts["student"])
        page.click("#login-form button[type=submit]")
        page.wait_for_function("() => window.__lab && window.__lab.ready", timeout=TIMEOUT_MS)
        assert page.locator("#login-form").count() == 0 and page.is_visible("#lab")
        assert page.inner_text("#sheet h2.lab-title") == "System identification of your motor and brake"
        # The same lab session as before: one per student and lab.
        labs_sessions = page.evaluate("() => window.__lab.panel.sessions.filter((s) => s.lab === 'system_id').length")
        assert labs_sessions == 1
        page.goto(lab_server.base_url + "/labs/no_such_lab")
        page.wait_for_selector("#messages .message", timeout=TIMEOUT_MS)
        assert page.inner_text("#lab-title") == "No such lab"
        page.goto(lab_server.base_url + "/instructor")
        page.wait_for_selector("text=This page is for instructors", timeout=TIMEOUT_MS)
        shots(page, "student-at-instructor-page")
        assert not errors, errors
    finally:
        context.close()


def test_a_submission_whose_answer_was_lost_is_resent_with_its_key_and_filed_once(browser, lab_server):
    # A student of their own, with the brake task's two attempts unspent by the tests before.
    from app import bootstrap

    with lab_server.app.state.db.session() as db:
        bootstrap.add_user(db, "student-lost", "lost-answer-password", "student", "demo")
    lab_server.accounts["student-lost"] = "lost-answer-password"
    context, page, errors = open_page(browser)
    try:
        log_in_at_bench(page, lab_server, "student-lost")
        page.goto(lab_server.base_url + "/labs/system_id")
        page.wait_for_function("() => window.__lab && window.__lab.ready", timeout=TIMEOUT_MS)
        before = page.evaluate("() => window.__lab.lab.tasks.find((t) => t.id === 'brake').attempts_used")
        keys: list[str] = []

        def lose_the_answer(route):
            # The server gets the POST and files it; the browser never hears back.
            keys.append(route.request.headers["idempotency-key"])
            route.fetch()
            route.abort()

        page.route("**/labs/system_id/tasks/brake/submissions", lose_the_answer)
        page.fill("#t-brake-k_brake", "2.0")
        page.click("#task-brake button[type=submit]")
        page.wait_for_selector("#task-brake .submit-note.bad", timeout=TIMEOUT_MS)
        assert "cannot be reached" in page.inner_text("#task-brake .submit-note")
        page.unroute("**/labs/system_id/tasks/brake/submissions")
        sent: list[str] = []
        page.on("request", lambda r: sent.append(r.headers.get("idempotency-key", "")) if r.method == "POST" else None)
        page.click("#task-brake button[type=submit]")
        page.wait_for_selector("#task-brake .feedback[data-status=graded]", timeout=GRADE_MS)
        assert sent == keys, (sent, keys)  # the same key again
        page.wait_for_function("(n) => window.__lab.lab.tasks.find((t) => t.id === 'brake').attempts_used > n",
                               arg=before, timeout=TIMEOUT_MS)
        assert page.evaluate("() => window.__lab.lab.tasks.find((t) => t.id === 'brake').attempts_used") == before + 1
        with api_client(lab_server, "student-lost") as student:
            mine = student.get("/courses/demo/students/student-lost/submissions").json()["data"]
        assert len([s for s in mine if s["task"] == "brake" and s["lab"] == "system_id"]) == before + 1
        assert not errors, errors
    finally:
        context.close()


def test_a_score_only_task_shows_the_score_and_no_checks(browser, lab_server):
    from labs.builtin import sheet_path

    source = (sheet_path("system_id").read_text(encoding="utf-8").replace("id: system_id\n", "id: sysid_score\n", 1)
              .replace("feedback: immediately", "feedback: score_only"))
    with api_client(lab_server, "instructor") as teacher:
        assert teacher.post("/labs", json={"source": source}).status_code == 201
        assert teacher.post("/labs/sysid_score/publish", json={"course": "demo"}).status_code == 200
    context, page, errors = open_page(browser)
    with context:
        log_in_at_bench(page, lab_server, "student")
        page.goto(lab_server.base_url + "/labs/sysid_score")
        page.wait_for_function("() => window.__lab && window.__lab.ready", timeout=TIMEOUT_MS)
        assert "score only" in page.inner_text("#task-brake .meta")
        page.fill("#t-brake-k_brake", "1.0")
        page.click("#task-brake button[type=submit]")
        page.wait_for_selector("#task-brake .feedback[data-status=graded]", timeout=GRADE_MS)
        assert "of 5 points" in page.inner_text("#task-brake .sub-status")
        assert page.locator("#task-brake table.checks").count() == 0
        assert not errors, errors


def test_feedback_after_the_deadline_is_held_back_and_says_when(browser, lab_server):
    from labs.builtin import sheet_path

    source = (sheet_path("system_id").read_text(encoding="utf-8").replace("id: system_id\n", "id: sysid_late\n", 1)
              .replace("feedback: immediately", "feedback: after_deadline")
              .replace("feedback: score_only", "feedback: after_deadline"))
    with api_client(lab_server, "instructor") as teacher:
        assert teacher.post("/labs", json={"source": source}).status_code == 201
        r = teacher.post("/labs/sysid_late/publish", json={"course": "demo", "deadline": "2031-06-30T17:00:00Z"})
        assert r.status_code == 200, r.text
    context, page, errors = open_page(browser)
    try:
        log_in_at_bench(page, lab_server, "student")
        page.goto(lab_server.base_url + "/labs/sysid_late")
        page.wait_for_function("() => window.__lab && window.__lab.ready", timeout=TIMEOUT_MS)
        assert "feedback after the deadline" in page.inner_text("#task-motor .meta")
        page.fill("#t-motor-K", "1.5")
        page.fill("#t-motor-tau", "1.0")
        page.click("#task-motor button[type=submit]")
        page.wait_for_selector("#task-motor .feedback[data-status=graded]", timeout=GRADE_MS)
        status = page.inner_text("#task-motor .sub-status")
        assert "after the deadline" in status and "2031" in status, status
        assert page.locator("#task-motor table.checks, #task-motor .run-plot").count() == 0
        assert "points" not in status
        assert not errors, errors
    finally:
        context.close()


def test_a_student_writes_a_controller_submits_it_and_reads_its_grade(browser, lab_server, shots):
    """A code task: the editor starts from the interface's skeleton; a syntax error comes back from the sandbox
    with its line marked and no attempt spent; the PI written as code is graded, its runs plotted. Since
    pid_tuning v4 the gains must meet the student's own spec on their own motor: the test writes the
    reference's design for them, from the variant and specs the instructor exports."""
    from labs.builtin.pid_tuning import reference

    with api_client(lab_server, "instructor") as teacher:
        exported = teacher.get("/courses/demo/labs/pid_tuning/variants").json()["data"]
    mine = next(d for d in exported if d["student"] == "student")
    source = labs.GivenVariant(mine["variant"], noise_seed=mine["noise_seed"], student="student", specs=mine["specs"])
    pi_code = reference.answer("speed_code", "student", source)["code"]

    context, page, errors = open_page(browser)
    try:
        log_in_at_bench(page, lab_server, "student")
        page.goto(lab_server.base_url + "/labs/pid_tuning")
        page.wait_for_function("() => window.__lab && window.__lab.ready", timeout=TIMEOUT_MS)
        task, editor = "#task-speed_code", "#t-speed_code-code"
        assert "class Controller:" in page.input_value(editor)
        assert "sample_period_s" in page.input_value(editor)
        page.fill(editor, pi_code.replace("def step(self, t, m):", "def step(self, t, m)"))
        page.click(f"{task} button[type=submit]")
        page.wait_for_selector(f"{task} .feedback[data-status=error]", timeout=GRADE_MS)
        feedback = page.inner_text(f"{task} .feedback")
        assert "Not graded — no attempt spent" in feedback and "Attempt 1" not in feedback, feedback
        assert "SyntaxError (line 12)" in feedback
        assert page.inner_text(f"{task} .code-gutter .bad").strip() == "12"
        shots(page, "student-code-syntax-error")
        page.fill(editor, pi_code + "print('settled, I hope')\n")
        page.click(f"{task} button[type=submit]")
        page.wait_for_selector(f"{task} .feedback[data-status=graded] .run-plot canvas", timeout=GRADE_MS)
        assert "10 of 10 points" in page.inner_text(f"{task} .sub-status")
        # Issue 19: the syntax error is no attempt in the list either; the graded one is attempt 1, not 2.
        page.wait_for_function("(t) => document.querySelector(t + ' .meta').textContent.includes('9 of 10 attempts left')",
                               arg=task, timeout=TIMEOUT_MS)
        options = page.eval_on_selector_all(f"{task} select.history option", "els => els.map(e => e.textContent)")
        assert options == ["Attempt 1 · 100 %", "Not graded · format error, no attempt spent"], options
        assert "settled, I hope" in page.inner_text(f"{task} .code-output")
        assert page.locator(f"{task} .code-gutter .bad").count() == 0
        page.locator(f"{task} .feedback").scroll_into_view_if_needed()
        shots(page, "student-code-graded")
        assert not errors, errors
    finally:
        context.close()


def test_a_student_reads_their_own_specification_on_the_task(browser, lab_server, shots):
    """load_emulation's tasks are each student's own (an inertia to emulate, a recovery time constant): the page
    shows the student's values, the ones the API gives them, and an instructor's preview of that student too."""
    with api_client(lab_server, "student") as api:
        tasks = {t["id"]: t for t in api.get("/labs/load_emulation").json()["tasks"]}
    inertia = {s["name"]: s for s in tasks["inertia"]["specs"]}
    assert set(inertia) == {"inertia", "recovery"} and all(s["value"] is not None for s in inertia.values())
    context, page, errors = open_page(browser)
    with context:
        log_in_at_bench(page, lab_server, "student")
        page.goto(lab_server.base_url + "/labs/load_emulation")
        box = page.wait_for_selector("#task-inertia .specs", timeout=TIMEOUT_MS)
        text = box.inner_text()
        assert "Your specification" in text
        for spec in inertia.values():
            assert f"{spec['label']}: {spec['value']:g} {spec['unit']}" in text, text
        shots(page, "student-specification", full_page=True)
        assert not errors, errors
    context, page, errors = open_page(browser)
    with context:
        log_in_at_bench(page, lab_server, "instructor")
        page.goto(lab_server.base_url + "/instructor")
        page.wait_for_selector("#sheet-table tr[data-lab=load_emulation]", timeout=TIMEOUT_MS)
        page.click("#sheet-table tr[data-lab=load_emulation] button:text(\"select\")")
        page.select_option("#preview-student", "student")
        page.click("#preview")
        box = page.wait_for_selector("#preview-box .task[data-task=inertia] .specs", timeout=TIMEOUT_MS)
        assert f"{inertia['recovery']['value']:g} s" in box.inner_text(), box.inner_text()
        assert not errors, errors
