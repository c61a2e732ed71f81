"""The audit on the instructor's page: pick a built-in lab, ask for its audit, read the table with the
figures past their thresholds marked (screenshot in out/browser/instructor-lab-audit.png)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from app.bootstrap import DEMO_FILE

pytestmark = pytest.mark.browser
TIMEOUT_MS = 20_000
#: The audit computes on the server: system_id's two answer tasks on 10 variants, a few seconds.
AUDIT_MS = 60_000


@pytest.fixture(scope="module")
def audit_server(serve, tmp_path_factory) -> Iterator[object]:
    data = tmp_path_factory.mktemp("audit-data")
    with serve(data) as bench:
        bench.accounts = dict(line.split() for line in (data / DEMO_FILE).read_text().splitlines())
        yield bench


def test_an_instructor_audits_a_lab_from_the_sheets_tab(browser, audit_server, shots):
    context = browser.new_context(viewport={"width": 1400, "height": 1000})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    try:
        page.goto(audit_server.base_url + "/")
        page.wait_for_selector("#login-form", state="visible", timeout=TIMEOUT_MS)
        page.fill("input[name=username]", "instructor")
        page.fill("input[name=password]", audit_server.accounts["instructor"])
        page.click("#login-form button[type=submit]")
        page.wait_for_selector("#nav a", timeout=TIMEOUT_MS)
        page.goto(audit_server.base_url + "/instructor#sheets")
        page.wait_for_function("() => window.__instructor && window.__instructor.ready", timeout=TIMEOUT_MS)
        page.click("#sheet-table tr[data-lab=system_id] button:has-text('select')")
        page.fill("#audit-variants", "10")
        page.click("#audit")
        page.wait_for_selector("#audit-box table.audit tr[data-task=brake]", timeout=AUDIT_MS)
        motor = page.inner_text("#audit-box tr[data-task=motor]")
        # The motor task meets every threshold since its retune (issue 16): nothing marked bad, the reference
        # at full marks on every variant drawn.
        assert page.locator("#audit-box tr[data-task=motor] td.bad").count() == 0, motor
        assert "100 %" in page.inner_text("#audit-box tr[data-task=motor] td:nth-child(4)")
        page.locator("#audit-box").scroll_into_view_if_needed()
        shots(page, "instructor-lab-audit")
        assert not errors, errors
    finally:
        context.close()
