"""A student's working day at the bench: a reload keeps their session, a lost server is said at once and
its return too, and on a phone the plots come before the settings. Screenshots go to out/browser/."""

from __future__ import annotations

import time
from urllib.parse import parse_qs, urlparse

import pytest

pytestmark = pytest.mark.browser

TIMEOUT_MS = 20_000


def test_a_reload_opens_the_session_the_student_was_using(browser, bench_server, shots):
    context = browser.new_context(viewport={"width": 1280, "height": 900})
    page = context.new_page()
    try:
        bench_server.log_in(page)
        page.click("#new-session")
        page.wait_for_function("() => window.__bench.sessions.length >= 2", timeout=TIMEOUT_MS)
        ids = page.evaluate("() => window.__bench.sessions.map((s) => s.id)")
        chosen = ids[0] if page.evaluate("() => window.__bench.session.id") != ids[0] else ids[1]
        page.select_option("#session-list", chosen)
        page.wait_for_function("(id) => window.__bench.session.id === id", arg=chosen, timeout=TIMEOUT_MS)
        # The address names it, so a reload (or the link, pasted in another tab) opens it again.
        assert parse_qs(urlparse(page.url).query)["session"] == [chosen]
        page.reload()
        page.wait_for_function("() => window.__bench.session", timeout=TIMEOUT_MS)
        assert page.evaluate("() => window.__bench.session.id") == chosen
        assert page.input_value("#session-list") == chosen
        # A fresh visit to the bench's plain address: the one this browser used last.
        page.goto(bench_server.base_url + "/")
        page.wait_for_function("() => window.__bench.session", timeout=TIMEOUT_MS)
        assert page.evaluate("() => window.__bench.session.id") == chosen
    finally:
        context.close()


def test_a_lost_server_is_said_within_two_seconds_and_its_return_too(browser, serve, tmp_path, shots):
    data = tmp_path / "outage"
    context = browser.new_context(viewport={"width": 1280, "height": 900})
    page = context.new_page()
    try:
        with serve(data) as bench:
            port = urlparse(bench.base_url).port
            bench.log_in(page)
            page.click("#run")
            page.wait_for_function("() => window.__bench.session.status === 'running'", timeout=TIMEOUT_MS)
            page.wait_for_function("() => window.__bench.samples > 200", timeout=TIMEOUT_MS)
        # The server is gone (its block ended: stopped as an operator stops it).
        lost_at = time.monotonic()
        page.wait_for_selector("#outage", state="visible", timeout=2_000)
        said_after_s = time.monotonic() - lost_at
        assert "No connection to the server" in page.inner_text("#outage")
        assert "running" not in page.inner_text("#status")  # no "Rig running" over frozen plots
        shots(page, "bench-server-lost")
        with serve(data, port) as again:
            page.wait_for_selector("#outage", state="detached", timeout=TIMEOUT_MS)
            # What resumes: the page says so, and the rig's status is the server's own after its restart.
            page.wait_for_selector(".message.info:has-text('Connected to the server again')", timeout=TIMEOUT_MS)
            page.wait_for_function("() => window.__bench.session.status === 'stopped'", timeout=TIMEOUT_MS)
            assert "recording is kept" in page.inner_text("#status")
            shots(page, "bench-server-back")
            assert again.base_url.endswith(f":{port}")
        assert said_after_s < 2.0
    finally:
        context.close()


def test_on_a_phone_the_plots_come_before_the_settings_and_the_pickers_keep_their_labels(
        browser, bench_server, shots):
    context = browser.new_context(viewport={"width": 390, "height": 844}, device_scale_factor=2, is_mobile=True,
                                  has_touch=True)
    page = context.new_page()
    try:
        bench_server.log_in(page)
        top = {sel: page.eval_on_selector(sel, "e => e.getBoundingClientRect().top + window.scrollY")
               for sel in ("#run", "#plot-area", "#settings", ".side")}
        assert top["#run"] < top["#plot-area"] < top["#settings"] < top[".side"], top
        # The plots start within the first screen, under the run buttons.
        assert top["#plot-area"] < 844, top
        overflow = page.evaluate("() => document.documentElement.scrollWidth - window.innerWidth")
        assert overflow <= 0, f"the page is {overflow} px wider than the phone"
        for label in ("On", "Rig", "Session"):
            assert page.locator(f".session-pick .lbl:text-is('{label}')").is_visible(), label
        # The session's whole name shows in its picker (not clipped at a fixed width).
        fits = page.eval_on_selector("#session-list", "e => e.scrollWidth <= e.clientWidth + 1")
        assert fits
        # Each chart keeps its time axis inside its box, under a legend that wraps to three lines.
        clipped = page.evaluate("""() => [...document.querySelectorAll('.plot')].filter((box) => {
            const axis = box.querySelector('.u-axis');
            return axis && axis.getBoundingClientRect().bottom > box.getBoundingClientRect().bottom + 1;
        }).length""")
        assert clipped == 0
        shots(page, "bench-phone-390")
    finally:
        context.close()
