"""The bench as a student meets it: messages in one place, plots they can read
(legends with values, sensible ranges, labels that fit, history after a
reload), sessions they can name and delete, and a recordings list that keeps
up. Screenshots go to out/browser/ (look at them).
"""

from __future__ import annotations

import uuid

import pytest

from app import bootstrap

pytestmark = pytest.mark.browser

TIMEOUT_MS = 20_000


def open_bench(browser, width=1280, height=720):
    context = browser.new_context(viewport={"width": width, "height": height})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    return context, page, errors




def new_session(page) -> str:
    before = page.evaluate("() => window.__bench.session?.id")
    page.click("#new-session")
    page.wait_for_function("(b) => window.__bench.session && window.__bench.session.id !== b", arg=before,
                           timeout=TIMEOUT_MS)
    return page.evaluate("() => window.__bench.session.id")


def run(page) -> None:
    page.click("#run")
    page.wait_for_function("() => window.__bench.session.status === 'running'", timeout=TIMEOUT_MS)


def stop(page) -> None:
    page.click("#stop")
    page.wait_for_function("() => window.__bench.session.status === 'stopped'", timeout=TIMEOUT_MS)


def box(page, selector):
    return page.eval_on_selector(selector, "e => { const r = e.getBoundingClientRect(); "
                                           "return {top: r.top, bottom: r.bottom, left: r.left, right: r.right}; }")


def test_a_wrong_password_then_a_good_login_leaves_no_stale_message(browser, bench_server, shots):
    context, page, errors = open_bench(browser)
    try:
        page.goto(bench_server.base_url + "/")
        page.wait_for_selector("#login-form", state="visible", timeout=TIMEOUT_MS)
        page.fill("input[name=username]", bench_server.username)
        page.fill("input[name=password]", "not-the-password")
        page.click("#login-form button[type=submit]")
        page.wait_for_selector("#messages .message:has-text('Wrong user name or password')", timeout=TIMEOUT_MS)
        assert page.locator("#messages .message button[aria-label=Dismiss]").count() == 1
        shots(page, "login-wrong-password")
        bench_server.log_in(page)
        assert page.locator("#messages .message:has-text('Wrong user name')").count() == 0
        # One message at a time, in the page's flow: never over the first chart.
        page.click("#new-session")
        page.click("#new-session")
        # Counted the moment one shows (an info message dismisses itself after a while).
        shown = page.wait_for_function("""() => { const n = document.querySelectorAll('#messages .message').length;
          return n > 0 && document.querySelector('#messages .message.info') ? n : null; }""", timeout=TIMEOUT_MS)
        assert shown.json_value() == 1
        assert box(page, "#messages")["bottom"] <= box(page, "#plot-area .plot")["top"]
        shots(page, "bench-with-a-message")
        assert not errors, errors
    finally:
        context.close()


def test_the_first_login_opens_one_session(browser, bench_server):
    name = f"newcomer-{uuid.uuid4().hex[:6]}"
    with bench_server.app.state.db.session() as db:
        bootstrap.add_user(db, name, "first-login-pass", "student", "demo")
    context, page, errors = open_bench(browser)
    try:
        bench_server.log_in(page, name, "first-login-pass")
        page.wait_for_timeout(500)
        assert page.evaluate("() => window.__bench.sessions.length") == 1
        # Named after its rig as GET /rigs names it (the page types no rig name of its own).
        rig_name = page.evaluate("() => window.__bench.rigs.fractional.name")
        assert page.inner_text("#session-name") == f"{rig_name} 1"
        assert not errors, errors
    finally:
        context.close()


LEGEND = "(id) => [...document.querySelectorAll(`.plot[data-chart=${id}] .u-legend td.u-value`)].map(e => e.textContent)"
CLIPPED = """() => [...window.__bench.plots.charts.values()].flatMap(({ chart, plot }) => {
  const axis = plot.axes[1];
  plot.ctx.font = axis.font[0];
  const widest = Math.max(0, ...(axis._values || []).map((v) => plot.ctx.measureText(String(v)).width / devicePixelRatio));
  return widest + axis.ticks.size + axis.gap > axis._size ? [[chart.id, axis._values, axis._size]] : [];
})"""


def test_plots_have_legends_ranges_that_read_and_history_after_a_reload(browser, bench_server, shots):
    context, page, errors = open_bench(browser)
    try:
        bench_server.log_in(page)
        sid = new_session(page)
        page.select_option("#plot-window", "5")
        # A constant brake load of 3 V ≙ 0.075 N·m: its chart reads 0.075, not a ±1 axis around 0.
        page.fill("#f-load-profile-offset", "3")
        page.press("#f-load-profile-offset", "Enter")
        page.wait_for_function("() => document.getElementById('apply-state').textContent.includes('Applied')",
                               timeout=TIMEOUT_MS)
        run(page)
        page.wait_for_function("() => { const l = window.__bench.plots.latest; return l && Math.abs(l.brake_torque - 0.075) < 1e-6; }",
                               timeout=TIMEOUT_MS)
        page.wait_for_timeout(500)
        lo, hi = page.evaluate("() => { const p = window.__bench.plots.charts.get('brake').plot; "
                               "return [p.scales.y.min, p.scales.y.max]; }")
        assert lo >= -1e-9 and 0.1 < hi < 0.2, (lo, hi)
        assert not page.evaluate(CLIPPED)

        # Legends: each colour named, values shown; under the cursor they follow it.
        labels = page.eval_on_selector_all(".plot[data-chart=speed] .u-legend th", "els => els.map(e => e.textContent)")
        assert [lab.strip() for lab in labels[1:]] == ["reference", "measured", "true ω (model)"], labels
        newest = page.evaluate(LEGEND, "speed")
        assert all(v.endswith("rad/s") for v in newest[1:]), newest
        plot = box(page, ".plot[data-chart=speed] .u-over")
        page.mouse.move(plot["left"] + 30, (plot["top"] + plot["bottom"]) / 2)
        page.wait_for_timeout(200)
        hovered = page.evaluate(LEGEND, "speed")
        assert hovered[0] != newest[0] and hovered[0].endswith(" s"), (hovered, newest)
        shots(page, "plots-legend-under-cursor")
        page.mouse.move(5, 700)

        # History: the window is filled from the recording at once after a reload, and for a longer window.
        page.wait_for_function("() => window.__bench.samples * window.__bench.session.sample_period_s > 7",
                               timeout=TIMEOUT_MS)
        assert page.evaluate("() => window.__bench.plots.spanS()") < 5.3
        page.select_option("#plot-window", "10")
        page.wait_for_function("() => window.__bench.plots.spanS() > 6.5", timeout=5000)
        page.reload()
        page.wait_for_function("() => window.__bench.session && window.__bench.plots", timeout=TIMEOUT_MS)
        if page.evaluate("() => window.__bench.session.id") != sid:
            page.select_option("#session-list", sid)
            page.wait_for_function("(sid) => window.__bench.session.id === sid", arg=sid, timeout=TIMEOUT_MS)
        page.wait_for_function("() => window.__bench.plots.spanS() > 6.5", timeout=5000)
        assert page.input_value("#plot-window") == "10"  # the window chosen is kept across reloads
        page.wait_for_timeout(800)
        shots(page, "plots-after-reload")
        stop(page)

        # A gap in the stream (a client that fell behind) breaks the line instead of joining across it.
        has_null = "() => window.__bench.plots.rings.get('speed').arrays()[2].some((v) => v === null)"
        page.wait_for_function("() => window.__bench.plots.lastT !== undefined", timeout=TIMEOUT_MS)
        # The stopped run's last frames may still be on their way; one arriving after the made-up frame
        # goes back in time and (as a reset does) clears the traces, so wait for the stream to go quiet.
        page.wait_for_function("""() => { const p = window.__bench.plots, now = performance.now();
          if (p._quietT !== p.lastT) { p._quietT = p.lastT; p._quietSince = now; }
          return now - p._quietSince > 700; }""", polling=100, timeout=TIMEOUT_MS)
        assert not page.evaluate(has_null)
        page.evaluate("""() => { const p = window.__bench.plots, t0 = p.lastT + 1;
          const t = Array.from({length: 50}, (_, k) => t0 + k * 0.005);
          p.add(1e9, {t, reference: t.map(() => 4), velocity: t.map(() => 4), omega: t.map(() => 4)}, 1000); }""")
        assert page.evaluate(has_null)
        page.locator(".plot-head .title").first.wait_for()
        note = page.inner_text("#unit-note")
        assert "ounce-inches" in note and "force × arm" in note and ".js" not in note
        assert not errors, errors
    finally:
        context.close()


def test_sessions_renamed_deleted_and_the_recordings_list_keeps_up(browser, bench_server, shots):
    context, page, errors = open_bench(browser)
    try:
        bench_server.log_in(page)
        sid = new_session(page)
        page.click("#rename")
        page.fill("#rename-input", "Step test, Kp 12")
        page.press("#rename-input", "Enter")
        page.wait_for_function("() => document.getElementById('session-name').textContent === 'Step test, Kp 12'",
                               timeout=TIMEOUT_MS)
        page.wait_for_selector(f"#session-list option[value='{sid}']:has-text('Step test, Kp 12')", state="attached",
                               timeout=TIMEOUT_MS)
        assert "Step test, Kp 12" in page.inner_text("#recordings li.current")

        # The list counts the running rig's recording as it grows (Record on), without a refresh button.
        run(page)
        page.click("#record")
        seconds = "() => Number(document.querySelector('#recordings li.current span').dataset.samples)"
        page.wait_for_function(f"() => ({seconds})() > 500", timeout=TIMEOUT_MS)
        first = page.evaluate(seconds)
        page.wait_for_function(f"(n) => ({seconds})() > n + 1000", arg=first, timeout=TIMEOUT_MS)

        # Reset says so for a moment; it is not a message that stays on the status line.
        page.click("#reset")
        page.wait_for_selector("#messages .message.info:has-text('Reset')", timeout=TIMEOUT_MS)
        stop(page)
        page.reload()
        page.wait_for_function("() => window.__bench.session", timeout=TIMEOUT_MS)
        page.select_option("#session-list", sid)
        page.wait_for_function("(sid) => window.__bench.session.id === sid", arg=sid, timeout=TIMEOUT_MS)
        assert "Reset" not in page.inner_text("#status")

        # The rig selector's text fits its box (18 px: Chromium's drop-down arrow).
        fits = page.evaluate("""() => { const s = document.getElementById('rig-kind'), c = document.createElement('canvas').getContext('2d');
          c.font = getComputedStyle(s).font;
          return [...s.options].map((o) => [o.text, c.measureText(o.text).width + 18, s.clientWidth]); }""")
        assert all(need <= have for _, need, have in fits), fits
        shots(page, "bench-session-renamed")

        # Delete, after a confirmation.
        dialogs: list[str] = []
        page.once("dialog", lambda d: (dialogs.append(d.message), d.accept()))
        page.click("#delete")
        page.wait_for_function("(sid) => !window.__bench.sessions.some((s) => s.id === sid)", arg=sid,
                               timeout=TIMEOUT_MS)
        assert dialogs and "Step test, Kp 12" in dialogs[0] and "cannot be undone" in dialogs[0]
        assert page.locator(f"#session-list option[value='{sid}']").count() == 0
        # Dismissed, the confirmation deletes nothing.
        other = page.wait_for_function("() => window.__bench.session && window.__bench.session.id",
                                       timeout=TIMEOUT_MS).json_value()
        page.once("dialog", lambda d: d.dismiss())
        page.click("#delete")
        page.wait_for_timeout(300)
        assert page.evaluate("(id) => window.__bench.sessions.some((s) => s.id === id)", other)
        assert not errors, errors
    finally:
        context.close()


def test_tablet_keeps_messages_and_legends_readable(browser, bench_server, shots):
    context, page, errors = open_bench(browser, 800, 1100)
    try:
        bench_server.log_in(page)
        assert page.evaluate("() => document.documentElement.scrollWidth - window.innerWidth") <= 0
        assert not page.evaluate(CLIPPED)
        shots(page, "bench-800-student")
        assert not errors, errors
    finally:
        context.close()
