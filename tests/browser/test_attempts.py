"""An attempt keeps what was sent: the student reads their own K and τ beside the checks on the lab page,
and the instructor reads them (and a controller's code, folded) in the gradebook's submission view, then
regrades it and finds the old grade in its trail. Screenshots go to out/browser/ (look at them)."""

from __future__ import annotations

from collections.abc import Iterator

import httpx
import pytest

from labs.builtin.pid_tuning.reference import PI_CODE

pytestmark = pytest.mark.browser

TIMEOUT_MS = 20_000
#: A grade waits for a worker process (its first run compiles the rig's kernels).
GRADE_MS = 120_000
MOTOR = {"K": 1.2, "tau": 0.35}


@pytest.fixture(scope="module")
def server(serve, tmp_path_factory) -> Iterator[object]:
    with serve(tmp_path_factory.mktemp("attempts-data")) as bench:
        yield bench


def _accounts(server) -> dict[str, str]:
    from app.bootstrap import DEMO_FILE

    return dict(line.split() for line in (server.app.state.settings.data_dir / DEMO_FILE).read_text().splitlines())


def api_client(server, who: str) -> httpx.Client:
    token = httpx.post(f"{server.base_url}/api/v1/auth/token",
                       data={"username": who, "password": _accounts(server)[who]}).json()["access_token"]
    return httpx.Client(base_url=f"{server.base_url}/api/v1", headers={"Authorization": f"Bearer {token}"},
                        timeout=30)


def log_in(page, server, who: str) -> None:
    page.goto(server.base_url + "/")
    page.wait_for_selector("#login-form", state="visible", timeout=TIMEOUT_MS)
    page.fill("input[name=username]", who)
    page.fill("input[name=password]", _accounts(server)[who])
    page.click("#login-form button[type=submit]")
    page.wait_for_selector("#nav a", timeout=TIMEOUT_MS)


def sent_rows(page, box: str) -> dict[str, str]:
    return dict(page.eval_on_selector_all(f"{box} .sent-values tr",
                                          "rows => rows.map(r => [r.cells[0].textContent, r.cells[1].textContent])"))


def test_the_answer_sent_shows_in_the_students_attempts_and_the_instructors_submission_view(browser, server, shots):
    with api_client(server, "student") as student:
        motor = student.post("/labs/system_id/tasks/motor/submissions", json=MOTOR)
        code = student.post("/labs/pid_tuning/tasks/speed_code/submissions", json={"code": PI_CODE})
        assert motor.status_code == 202 and code.status_code == 202, (motor.text, code.text)

    context = browser.new_context(viewport={"width": 1400, "height": 900})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    try:
        # The student's attempt list: the K and τ they sent, with the sheet's units, beside the checks.
        log_in(page, server, "student")
        page.goto(server.base_url + "/labs/system_id")
        page.wait_for_function("() => window.__lab && window.__lab.ready", timeout=TIMEOUT_MS)
        task = "#task-motor"
        page.wait_for_selector(f"{task} .feedback[data-status=graded] table.checks", timeout=GRADE_MS)
        assert sent_rows(page, task) == {"Motor gain K": "1.2 (rad/s)/V", "Time constant τ": "0.35 s"}
        sent, checks = (page.locator(f"{task} {s}").bounding_box() for s in (".sent", "table.checks"))
        assert sent["x"] + sent["width"] <= checks["x"] or sent["y"] + sent["height"] <= checks["y"]  # beside
        page.locator(task).scroll_into_view_if_needed()
        shots(page, "student-attempt-shows-what-was-sent")

        # The instructor's submission view: the same numbers; then the code of the code task, folded.
        context.close()
        context = browser.new_context(viewport={"width": 1400, "height": 900})
        page = context.new_page()
        page.on("pageerror", lambda exc: errors.append(str(exc)))
        log_in(page, server, "instructor")
        page.goto(server.base_url + "/instructor#gradebook")
        page.wait_for_function("() => window.__instructor && window.__instructor.ready", timeout=TIMEOUT_MS)
        cell = "#gradebook tr[data-student=student] td[data-key='system_id/motor']"
        page.wait_for_selector(cell, timeout=TIMEOUT_MS)
        page.click(cell)
        page.wait_for_selector("#sub-box .sent", timeout=TIMEOUT_MS)
        assert sent_rows(page, "#sub-box") == {"Motor gain K": "1.2 (rad/s)/V", "Time constant τ": "0.35 s"}
        assert page.input_value("#dist-task") == "system_id/motor"  # the per-check table follows the task

        # Regraded: the grade trail keeps the grade it had.
        before = page.inner_text("#sub-box .sub-status")
        page.click("#regrade-one")
        page.wait_for_selector("#sub-box .trail li[data-kind=regrade]", timeout=GRADE_MS)
        page.wait_for_function("() => !document.querySelector('#sub-box .trail li[data-kind=regrade]')"
                               ".textContent.includes('grading…')", timeout=GRADE_MS)
        trail = page.inner_text("#sub-box .trail")
        assert "regraded by instructor" in trail and "Regraded on sheet version" in trail, trail
        assert page.inner_text("#sub-box .sub-status").split(" · ")[0] == before.split(" · ")[0]
        page.locator("#sub-box").scroll_into_view_if_needed()
        shots(page, "instructor-submission-shows-what-was-sent", full_page=True)

        # The whole task again (asked to confirm): a second regrade in the trail, the answer still beside it.
        page.once("dialog", lambda dialog: dialog.accept())
        page.click("#regrade-task")
        page.wait_for_function("() => document.querySelectorAll('#sub-box .trail li[data-kind=regrade]').length === 2 && "
                               "![...document.querySelectorAll('#sub-box .trail li')].some(li => li.textContent.includes('grading…'))",
                               timeout=GRADE_MS)
        assert sent_rows(page, "#sub-box") == {"Motor gain K": "1.2 (rad/s)/V", "Time constant τ": "0.35 s"}
        page.wait_for_selector("#check-table tbody tr", timeout=TIMEOUT_MS)
        assert page.inner_text("#check-table tbody tr td:first-child") == "model"

        code_cell = "#gradebook tr[data-student=student] td[data-key='pid_tuning/speed_code']"
        for _ in range(90):
            if page.inner_text(code_cell) != "—":
                break
            page.wait_for_timeout(1000)
            page.click(".tabs button[data-tab=gradebook]")
        page.click(code_cell)
        page.wait_for_selector("#sub-box .sent details.sent-code-fold", timeout=TIMEOUT_MS)
        assert page.get_attribute("#sub-box .sent details.sent-code-fold", "open") is None  # folded: it is long
        page.click("#sub-box .sent details.sent-code-fold summary")
        assert page.inner_text("#sub-box .sent pre.sent-code") == PI_CODE
        page.locator("#sub-box").scroll_into_view_if_needed()
        shots(page, "instructor-submission-shows-the-code-sent")
        assert not errors, errors
    finally:
        context.close()
