"""The lab bench in headless Chromium: log in as the demo student, run a rig,
change the setpoint, watch the plots advance and the 3D view turn.

Screenshots go to the test's tmp_path and to out/browser/ (gitignored).
"""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.browser

TIMEOUT_MS = 20_000


SHAFT = """() => { const m = window.__viserMutable; const n = m && m.nodeRefFromName['/rig/shaft'];
  return n ? n.quaternion.toArray() : null; }"""




def test_run_a_rig_change_the_setpoint_watch_it(browser, bench_server, shots):
    context = browser.new_context(viewport={"width": 1280, "height": 720}, view=True)
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    try:
        bench_server.log_in(page)
        page.click("#run")
        page.wait_for_function("() => window.__bench.session.status === 'running'", timeout=TIMEOUT_MS)
        page.wait_for_function("() => window.__bench.plots.points > 50", timeout=TIMEOUT_MS)
        before = page.evaluate("() => window.__bench.plots.points")
        page.wait_for_function(f"() => window.__bench.plots.points > {before + 50}", timeout=TIMEOUT_MS)

        # New setpoint: typed into the number field, applied by PATCH, seen in the stream.
        page.fill("#f-reference-amplitude", "4")
        page.press("#f-reference-amplitude", "Enter")
        page.wait_for_function("() => document.getElementById('apply-state').textContent.includes('Applied')",
                               timeout=TIMEOUT_MS)
        page.wait_for_function("() => Math.abs(window.__bench.plots.latest.reference - 4) < 1e-9",
                               timeout=TIMEOUT_MS)
        assert "oz-in" in page.inner_text("#unit-note")

        # A brake load, so the housing glows and the arm presses on the cell.
        page.fill("#f-load-profile-offset", "2")
        page.press("#f-load-profile-offset", "Enter")
        page.wait_for_function("() => Math.abs(window.__bench.plots.latest.brake_torque) > 0.01", timeout=TIMEOUT_MS)

        # The 3D view, in its iframe, through the app's relay.
        frame = page.frame_locator("#view")
        frame.locator("canvas").first.wait_for(timeout=TIMEOUT_MS)
        view = page.query_selector("#view").content_frame()
        view.wait_for_function(SHAFT, timeout=TIMEOUT_MS)
        first = view.evaluate(SHAFT)
        # The shaft node turns: its pose follows the running rig's measured angle.
        view.wait_for_function(f"(first) => {{ const q = ({SHAFT})(); return q && q.some((v, i) => v !== first[i]); }}",
                               arg=first, timeout=TIMEOUT_MS)
        sizes = view.evaluate("() => [...document.querySelectorAll('canvas')].map((c) => [c.width, c.height])")
        assert max(w * h for w, h in sizes) > 200 * 200, sizes
        page.wait_for_timeout(1500)  # let SwiftShader paint a few frames
        shots(page, "bench-1280x720")

        page.click("#stop")
        page.wait_for_function("() => window.__bench.session.status === 'stopped'", timeout=TIMEOUT_MS)
        # What the recordings take, against the student's quota (2 GiB by default).
        page.wait_for_function("() => /Storage: [0-9.]+ MB of 2\\.1 GB used/.test("
                               "document.getElementById('storage').textContent)", timeout=TIMEOUT_MS)
        shots(page, "bench-stopped-storage")
        href = page.get_attribute("#recordings li a", "href")
        csv = page.request.get(bench_server.base_url + href)
        assert csv.status == 200 and csv.text().startswith("#")
        assert not errors, errors
    finally:
        context.close()


def test_tablet_width_and_readable_errors(browser, bench_server, shots):
    context = browser.new_context(viewport={"width": 800, "height": 1100}, view=True)
    page = context.new_page()
    try:
        bench_server.log_in(page)
        overflow = page.evaluate("() => document.documentElement.scrollWidth - window.innerWidth")
        assert overflow <= 0, f"the page is {overflow} px wider than an 800 px tablet"

        # Out of range in the form: said on the page by the server's rule, nothing sent, the value in force kept.
        # (The value in force is whatever an earlier test on this shared bench left: read, not assumed.)
        in_force = page.input_value("#f-controller-pid-kp")
        page.fill("#f-controller-pid-kp", "2000")
        page.press("#f-controller-pid-kp", "Enter")
        page.wait_for_selector(".message:has-text('controller.pid.kp: must be in [0, 1000]')", timeout=TIMEOUT_MS)
        assert page.input_value("#f-controller-pid-kp") == in_force
        # The run card does not go on saying "Applied ✓": it names the field and the value the rig keeps.
        state = page.inner_text("#apply-state")
        assert state.startswith("Not applied: Kp") and f"keeps {in_force}" in state, state
        # A decimal comma is a decimal point.
        page.fill("#f-controller-pid-kp", "2,5")
        page.press("#f-controller-pid-kp", "Enter")
        page.wait_for_function("() => window.__bench.session.setup.controller.pid.kp === 2.5", timeout=TIMEOUT_MS)

        # Refused by the server: its reason, with the field, on the page.
        page.select_option("#f-controller-kind", "rc")
        page.fill("#f-controller-rc-period_s", "60")
        page.press("#f-controller-rc-period_s", "Enter")
        page.fill("#f-rig-sample_period_s", "0.1")
        page.press("#f-rig-sample_period_s", "Enter")
        page.wait_for_selector(".message:has-text('Not applied')", timeout=TIMEOUT_MS)
        assert "controller.rc.period_s" in page.inner_text("#apply-state")
        # Below the plots on a tablet, the view loads when scrolled to (the iframe is lazy).
        page.locator("#view").scroll_into_view_if_needed()
        page.query_selector("#view").content_frame().wait_for_function(SHAFT, timeout=TIMEOUT_MS)
        page.wait_for_timeout(1500)
        shots(page, "bench-800-tablet", full_page=True)
    finally:
        context.close()


def test_a_student_on_a_slow_laptop_switches_the_3d_view_off_and_on(browser, bench_server, shots):
    context = browser.new_context(viewport={"width": 1280, "height": 720}, view=True)
    page = context.new_page()
    try:
        bench_server.log_in(page)
        page.wait_for_function("() => document.getElementById('view').src.includes('/view/')", timeout=TIMEOUT_MS)
        page.uncheck("#view-on")
        # Off: nothing is drawn (no view document at all), and the page says how to bring it back.
        assert page.get_attribute("#view", "src") is None and page.is_hidden("#view")
        assert "Tick show" in page.inner_text("#view-off")
        shots(page, "bench-view-off")
        # The choice is the browser's: kept across a reload.
        page.reload()
        page.wait_for_function("() => window.__bench.session", timeout=TIMEOUT_MS)
        assert not page.is_checked("#view-on") and page.get_attribute("#view", "src") is None
        page.check("#view-on")
        page.wait_for_function("() => document.getElementById('view').src.includes('/view/')", timeout=TIMEOUT_MS)
        assert page.is_hidden("#view-off")
        page.query_selector("#view").content_frame().wait_for_function(SHAFT, timeout=TIMEOUT_MS)
    finally:
        context.close()
