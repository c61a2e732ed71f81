"""Recording on demand at the bench (issue 19, item 3): the rig plots without recording; Record keeps its
samples, says how fast that fills the student's storage and how many minutes are left; Stop recording keeps
what was recorded and the rig runs on. Screenshots go to out/browser/ (look at them)."""

from __future__ import annotations

import re

import pytest

from .test_student_bench import TIMEOUT_MS, new_session, open_bench, run, stop

pytestmark = pytest.mark.browser

RECORDED = "() => window.__bench.sessions.find((s) => s.id === window.__bench.session.id).recorded_samples"


def test_record_on_and_off_with_the_storage_left_at_that_rate(browser, bench_server, shots):
    context, page, errors = open_bench(browser)
    try:
        bench_server.log_in(page)
        new_session(page)
        run(page)
        page.wait_for_function("() => window.__bench.plots.points > 200", timeout=TIMEOUT_MS)
        # Plotting, not recording: the line says so and what Record would cost (PID rig, 1 kHz: 104 kB/s).
        line = page.inner_text("#record-state")
        assert line.startswith("Not recording") and "104 kB/s" in line, line
        assert re.search(r"\d+ h \d\d min of your storage left", line), line
        assert page.inner_text("#record") == "● Record"
        assert page.evaluate(RECORDED) == 0

        page.click("#record")
        page.wait_for_function("() => window.__bench.session.recording === true", timeout=TIMEOUT_MS)
        page.wait_for_function("() => document.getElementById('record-state').textContent.startsWith("
                               "'Recording to disk')", timeout=TIMEOUT_MS)
        page.wait_for_function(f"() => ({RECORDED})() > 1000", timeout=TIMEOUT_MS)
        line = page.inner_text("#record-state")
        # 2 GiB at 104 kB/s is 5 h 44 min: the server's own minutes_left, less the little recorded.
        found = re.search(r"Recording to disk at 104 kB/s — (\d+) h (\d\d) min left of your storage", line)
        assert found and (int(found[1]), int(found[2])) in {(5, 43), (5, 44)}, line
        assert page.inner_text("#record") == "■ Stop recording"
        assert page.get_attribute("#record", "aria-pressed") == "true"
        assert "s recorded" in page.inner_text("#recordings li.current")
        page.wait_for_function("() => /recording 104 kB\\/s: 5 h 4\\d min left/.test("
                               "document.getElementById('storage').textContent)", timeout=TIMEOUT_MS)
        shots(page, "bench-recording")

        page.click("#record")
        page.wait_for_function("() => window.__bench.session.recording === false", timeout=TIMEOUT_MS)
        page.wait_for_timeout(2500)  # the list refreshes every 2 s
        kept = page.evaluate(RECORDED)
        points = page.evaluate("() => window.__bench.plots.points")
        page.wait_for_function(f"() => window.__bench.plots.points > {points + 200}", timeout=TIMEOUT_MS)
        page.wait_for_timeout(2500)
        assert page.evaluate(RECORDED) == kept  # the plots go on, the recording does not
        assert page.inner_text("#record-state").startswith("Not recording")
        assert "left" not in page.inner_text("#storage")  # nothing records: no rate to say
        shots(page, "bench-recording-stopped")
        stop(page)
        assert not errors, errors
    finally:
        context.close()
