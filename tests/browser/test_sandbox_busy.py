"""Every sandbox in use, in the browser: a student who presses Run on my rig while another student's running
rig holds the server's only sandbox is told so on the bench at once, in a sentence that says what is short
and when to try again; their code is kept in the editor, no line marked, the rig keeps its controller.

Screenshots go to out/browser/ (look at them).
"""

from __future__ import annotations

import random
import time

import httpx
import pytest

from app import bootstrap
from labs.builtin.pid_tuning.reference import PI_CODE
from tests.conftest import require_sandbox

pytestmark = pytest.mark.browser

TIMEOUT_MS = 20_000
PASSWORD = "correct-horse-battery"


def test_a_student_is_told_at_once_when_no_sandbox_is_free(browser, serve, tmp_path, shots):
    require_sandbox()
    base = random.randrange(63000, 64900, 16)  # slot uids of its own: other test runs use 60000…
    with serve(tmp_path / "data", sandbox_slots=1, sandbox_uid_base=base, sandbox_lock_dir=tmp_path / "slots",
               sandbox_idle_s=600.0) as bench:
        with bench.app.state.db.session() as db:  # type: ignore[attr-defined]
            bootstrap.add_user(db, "other-student", PASSWORD, "student", "c1")
        other = httpx.Client(base_url=bench.base_url + "/api/v1", timeout=30.0)
        token = other.post("/auth/token", data={"username": "other-student", "password": PASSWORD})
        other.headers["Authorization"] = f"Bearer {token.json()['access_token']}"
        sid = other.post("/sessions", json={"rig": "fractional"}).json()["id"]
        # The one sandbox drives the other student's running rig: nothing to reclaim.
        r = other.put(f"/sessions/{sid}/controller", json={"code": PI_CODE, "run": True})
        assert r.status_code == 200, r.text

        context = browser.new_context(viewport={"width": 1400, "height": 1000})
        page = context.new_page()
        errors: list[str] = []
        page.on("pageerror", lambda exc: errors.append(str(exc)))
        try:
            bench.log_in(page)
            page.wait_for_selector("#my-code", state="visible", timeout=TIMEOUT_MS)
            page.click("#my-code-details summary")
            page.fill("#my-code-text", PI_CODE)
            began = time.monotonic()
            page.click("#my-code-run")
            page.wait_for_selector("#my-code .sandbox-busy", timeout=TIMEOUT_MS)
            assert time.monotonic() - began < 10  # not the launcher's 30 s wait
            said = page.inner_text("#my-code .sandbox-busy")
            assert "The one sandbox of this server is in use" in said and "Try again in 30 s" in said
            assert "Not loaded just now" in page.inner_text("#my-code .hint[aria-live]")
            assert page.input_value("#my-code-text") == PI_CODE
            assert page.locator("#my-code .code-gutter .bad").count() == 0
            assert page.evaluate("() => window.__bench.session.status") != "running"
            # In sight without scrolling: the page brings the sentence into view in the panel.
            assert page.locator("#my-code .sandbox-busy").is_visible()
            box, panel = (page.locator(q).bounding_box() for q in ("#my-code .sandbox-busy", "#my-code"))
            assert box and panel and box["y"] + box["height"] <= panel["y"] + panel["height"] + 1
            shots(page, "bench-my-controller-no-sandbox-free")
            assert not errors, errors
        finally:
            context.close()
            other.patch(f"/sessions/{sid}", json={"action": "stop"})
            other.close()


def test_start_on_a_rig_whose_sandbox_another_student_took_says_why(browser, serve, tmp_path, shots):
    """The student ran their code and stopped; another student's run took the one sandbox. Start is refused
    at once with the reason; the student's code is still the rig's controller, for when one is free."""
    require_sandbox()
    base = random.randrange(63000, 64900, 16)
    with serve(tmp_path / "data", sandbox_slots=1, sandbox_uid_base=base, sandbox_lock_dir=tmp_path / "slots",
               sandbox_idle_s=600.0) as bench:
        context = browser.new_context(viewport={"width": 1400, "height": 1000})
        page = context.new_page()
        errors: list[str] = []
        page.on("pageerror", lambda exc: errors.append(str(exc)))
        other = httpx.Client(base_url=bench.base_url + "/api/v1", timeout=30.0)
        sid = None
        try:
            bench.log_in(page)
            page.wait_for_selector("#my-code", state="visible", timeout=TIMEOUT_MS)
            page.click("#my-code-details summary")
            page.fill("#my-code-text", PI_CODE)
            page.click("#my-code-run")
            page.wait_for_function("() => window.__bench.session.status === 'running'", timeout=TIMEOUT_MS)
            page.click("#stop")
            page.wait_for_function("() => window.__bench.session.status === 'stopped'", timeout=TIMEOUT_MS)

            with bench.app.state.db.session() as db:  # type: ignore[attr-defined]
                bootstrap.add_user(db, "other-student", PASSWORD, "student", "c1")
            token = other.post("/auth/token", data={"username": "other-student", "password": PASSWORD})
            other.headers["Authorization"] = f"Bearer {token.json()['access_token']}"
            sid = other.post("/sessions", json={"rig": "fractional"}).json()["id"]
            # Our student's rig stands stopped: its sandbox goes to the other student's run at once.
            r = other.put(f"/sessions/{sid}/controller", json={"code": PI_CODE, "run": True})
            assert r.status_code == 200, r.text

            page.click("#run")
            page.wait_for_function("() => /sandbox/.test(document.getElementById('messages').textContent)",
                                   timeout=TIMEOUT_MS)
            said = page.inner_text("#messages .message")
            assert "The one sandbox of this server is in use" in said and "Try again in 30 s" in said
            assert "(code)" not in said  # nothing the student typed is at fault
            assert page.evaluate("() => window.__bench.session.status") == "stopped"
            mine = page.evaluate("async () => (await fetch('/api/v1/sessions/' + window.__bench.session.id"
                                 " + '/controller')).json()")
            assert mine["active"] is True and mine["code"] == PI_CODE
            shots(page, "bench-start-no-sandbox-free")
            assert not errors, errors
        finally:
            context.close()
            if sid is not None:
                other.patch(f"/sessions/{sid}", json={"action": "stop"})
            other.close()
