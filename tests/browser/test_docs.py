"""/docs in headless Chromium with every request off this server refused: the
API page still draws its operations (Swagger UI is served by the app)."""

from __future__ import annotations

from urllib.parse import urlsplit

import pytest

pytestmark = pytest.mark.browser


def test_docs_draws_the_api_with_no_outside_request(browser, bench_server, shots):
    context = browser.new_context(viewport={"width": 1100, "height": 800})
    page = context.new_page()
    here = urlsplit(bench_server.base_url).netloc
    outside: list[str] = []

    def only_here(route):
        if urlsplit(route.request.url).netloc == here or route.request.url.startswith("data:"):
            route.continue_()
        else:
            outside.append(route.request.url)
            route.abort()

    page.route("**/*", only_here)
    try:
        page.goto(bench_server.base_url + "/docs")
        page.wait_for_selector(".swagger-ui .opblock-summary-path", timeout=20_000)
        paths = page.eval_on_selector_all(".opblock-summary-path", "els => els.map((e) => e.textContent)")
        assert any("/api/v1/sessions" in p for p in paths), paths
        shots(page, "docs-offline")
        assert outside == [], outside
    finally:
        context.close()


def test_the_sheet_editor_links_to_the_sheet_format_drawn_as_tables(browser, bench_server, shots):
    context = browser.new_context(viewport={"width": 1100, "height": 900})
    page = context.new_page()
    try:
        page.goto(bench_server.base_url + "/docs/lab-sheets")
        page.wait_for_selector("#reference table", timeout=20_000)
        keys = page.eval_on_selector_all("#reference table code", "els => els.map((e) => e.textContent)")
        assert {"randomise", "checks", "overshoot_pct", "motor_gain", "guess_max"} <= set(keys), keys
        assert page.locator("#reference pre code").count() >= 1  # the worked example
        shots(page, "lab-sheet-reference")
        page.locator("#reference h3", has_text="task").first.scroll_into_view_if_needed()
        shots(page, "lab-sheet-reference-task")
        page.locator("#reference h2", has_text="Metrics").scroll_into_view_if_needed()
        shots(page, "lab-sheet-reference-metrics")
    finally:
        context.close()
