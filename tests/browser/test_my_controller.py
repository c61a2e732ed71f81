"""Run on my rig, in the browser: the student writes a controller on the bench, runs their rig with it,
reads what it printed; a controller that raises stops the rig with its own line marked.

Screenshots go to out/browser/ (look at them).
"""

from __future__ import annotations

import pytest

from labs.builtin.pid_tuning.reference import PI_CODE
from tests.conftest import require_sandbox

pytestmark = pytest.mark.browser

TIMEOUT_MS = 20_000


def test_a_student_runs_their_rig_with_their_own_controller(browser, bench_server, shots):
    require_sandbox()
    context = browser.new_context(viewport={"width": 1400, "height": 1000})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    try:
        bench_server.log_in(page)
        page.fill("#f-reference-amplitude", "5")
        page.press("#f-reference-amplitude", "Enter")
        page.wait_for_function("() => document.getElementById('apply-state').textContent.includes('Applied')",
                               timeout=TIMEOUT_MS)
        page.wait_for_selector("#my-code", state="visible", timeout=TIMEOUT_MS)
        page.click("#my-code-details summary")
        assert "class Controller:" in page.input_value("#my-code-text")
        code = PI_CODE.replace("        e = m.reference - m.velocity_rad_s",
                               "        if t == 0.0:\n            print('my controller starts', m.reference)\n"
                               "        e = m.reference - m.velocity_rad_s")
        page.fill("#my-code-text", code)
        page.click("#my-code-run")
        page.wait_for_function("() => document.querySelector('#my-code .hint[aria-live]').textContent"
                               ".includes('Your code drives')", timeout=TIMEOUT_MS)
        page.wait_for_function("() => window.__bench.session.status === 'running'", timeout=TIMEOUT_MS)
        # The built-in law's gains are not what drives the rig now: greyed, with the reason; the loop is kept
        # (it says what the reference is).
        assert page.is_disabled("#f-controller-pid-kp") and page.is_disabled("#f-controller-kind")
        assert not page.is_disabled("#f-controller-loop")
        assert "Your own code drives this rig" in page.inner_text("#settings .superseded-note")
        page.wait_for_function("() => window.__bench.plots.points > 200", timeout=TIMEOUT_MS)
        # Closed loop on the sensors: the measured speed comes up to the 5 rad/s reference.
        page.wait_for_function("() => Math.abs(window.__bench.plots.latest.velocity - 5) < 0.3", timeout=TIMEOUT_MS)
        # Still running (a fault here says why: the server's message, not the page's copy of it).
        server = page.evaluate("async () => (await fetch('/api/v1/sessions/' + window.__bench.session.id)).json()")
        assert server["status"] == "running", (server["status"], server["message"])
        page.click("#stop")
        page.wait_for_function("() => window.__bench.session.status === 'stopped'", timeout=TIMEOUT_MS)
        page.evaluate("() => window.__bench.code.refresh()")
        page.wait_for_selector("#my-code .code-output", timeout=TIMEOUT_MS)
        assert "my controller starts" in page.inner_text("#my-code .code-output")
        page.locator("#my-code").scroll_into_view_if_needed()
        shots(page, "bench-my-controller-running")

        # A controller that raises once the step is under way: the rig stops, the line is marked.
        page.fill("#my-code-text", PI_CODE.replace("        return u", "        return u if t < 0.3 else u / 0"))
        page.click("#my-code-run")
        page.wait_for_function("() => window.__bench.session.status === 'faulted'", timeout=TIMEOUT_MS)
        page.wait_for_selector("#my-code .code-fault", timeout=TIMEOUT_MS)
        assert "ZeroDivisionError" in page.inner_text("#my-code .code-report")
        assert page.inner_text("#my-code .code-gutter .bad").strip() == "18"
        assert "Your controller stopped the rig" in page.inner_text("#status")
        page.locator("#my-code .code-report").scroll_into_view_if_needed()
        shots(page, "bench-my-controller-fault")
        page.click("#my-code-builtin")
        page.wait_for_function("() => document.querySelector('#my-code .hint[aria-live]').textContent"
                               ".includes('built-in')", timeout=TIMEOUT_MS)
        assert not page.is_disabled("#f-controller-pid-kp") and page.locator("#settings .superseded-note").count() == 0
        assert not errors, errors
    finally:
        context.close()
