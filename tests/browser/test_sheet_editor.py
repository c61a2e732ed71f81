"""The instructor writes a sheet in the page's editor (CodeMirror, served from node_modules): the front matter and
the Markdown are highlighted, a long line wraps instead of running off to the right, Validate marks the problem
beside its line number, and the sheet format is one click away. Without CodeMirror on the server the page still
edits, in its textarea, and says why. Screenshots go to out/browser/ (look at them)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from app import pages
from app.bootstrap import DEMO_FILE

pytestmark = pytest.mark.browser

TIMEOUT_MS = 20_000
LONG = ("Step the amplifier's voltage from zero to six volts and hold it there while the flywheel spins up; "
        "read the steady speed off the plot, divide it by the voltage, and repeat the step twice more so that "
        "you can say how far apart your three estimates of the motor's gain K are before you submit any of them.")
#: A sheet with one mistake, a rig no server has, on line 5.
SHEET = f"""---
id: gain_lab
title: The motor's gain
version: 1
rig: tractor
seed: 1
fixes:
  controller.kind: open_loop
randomise:
  rig.motor.gain_rad_s_per_v: {{relative: 0.1}}
tasks:
  - id: gain
    title: The motor's gain from a voltage step
    points: 10
    submit:
      answer:
        K: {{type: number, unit: (rad/s)/V, label: Motor gain K}}
    checks:
      - {{name: K, metric: answer_relative_error_pct, args: {{field: K, truth: motor_gain}}, at_most: 3, points: 10}}
---
# The motor's gain

{LONG}
"""
BAD_LINE = 5


@pytest.fixture(scope="module")
def editor_server(serve, tmp_path_factory) -> Iterator[object]:
    data = tmp_path_factory.mktemp("editor-data")
    with serve(data) as bench:
        bench.accounts = dict(line.split() for line in (data / DEMO_FILE).read_text().splitlines())
        yield bench


def open_instructor_page(browser, server):
    context = browser.new_context(viewport={"width": 1400, "height": 900})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    page.goto(server.base_url + "/")
    page.wait_for_selector("#login-form", state="visible", timeout=TIMEOUT_MS)
    page.fill("input[name=username]", "instructor")
    page.fill("input[name=password]", server.accounts["instructor"])
    page.click("#login-form button[type=submit]")
    page.wait_for_selector("#nav a", timeout=TIMEOUT_MS)
    page.goto(server.base_url + "/instructor#sheets")
    page.wait_for_function("() => window.__instructor && window.__instructor.ready", timeout=TIMEOUT_MS)
    return context, page, errors


def test_an_instructor_types_a_sheet_sees_its_error_at_its_line_and_opens_the_format(
        browser, editor_server, sheet_editor, shots):
    context, page, errors = open_instructor_page(browser, editor_server)
    try:
        assert sheet_editor.kind(page) == "codemirror"
        assert page.is_hidden("#editor-note")
        sheet_editor.type(page, SHEET)
        assert sheet_editor.text(page) == SHEET

        # Highlighted: the front matter's keys are drawn unlike the Markdown's heading and unlike its prose.
        # (CodeMirror parses in idle time: on a busy machine the spans come a moment after the text.)
        page.wait_for_function("""() => {
            const lines = [...document.querySelectorAll('#editor .cm-line')];
            return [...document.querySelectorAll('#editor .cm-line span')].some((e) => e.textContent === 'title')
                && lines.some((e) => e.textContent.startsWith('# The') && e.querySelector('span'))
                && lines.some((e) => e.textContent.startsWith('Step the')); }""", timeout=TIMEOUT_MS)
        key = page.evaluate("() => getComputedStyle([...document.querySelectorAll('#editor .cm-line span')]"
                            ".find((e) => e.textContent === 'title')).color")
        heading = page.evaluate("() => getComputedStyle([...document.querySelectorAll('#editor .cm-line')]"
                                ".find((e) => e.textContent.startsWith('# The')).querySelector('span')).fontWeight")
        prose = page.evaluate("() => getComputedStyle([...document.querySelectorAll('#editor .cm-line')]"
                              ".find((e) => e.textContent.startsWith('Step the'))).color")
        assert key != prose, (key, prose)
        assert heading in ("700", "bold"), heading

        # The long line wraps: nothing runs off to the right, and its line is several rows tall.
        scroller = page.evaluate("() => { const s = document.querySelector('#editor .cm-scroller');"
                                 " return [s.scrollWidth, s.clientWidth]; }")
        assert scroller[0] <= scroller[1], scroller
        rows = page.evaluate("""() => {
            const line = [...document.querySelectorAll('#editor .cm-line')].find((e) => e.textContent.startsWith('Step the'));
            const height = parseFloat(getComputedStyle(line).lineHeight);
            return line.getBoundingClientRect().height / height;
        }""")
        assert rows >= 2, rows

        # Validate: the unknown rig is marked beside line 5, and its note says what is wrong there.
        page.click("#validate")
        page.wait_for_selector("#editor .cm-issues .err", timeout=TIMEOUT_MS)
        assert sheet_editor.marked_lines(page) == [BAD_LINE]
        assert "rig" in page.get_attribute("#editor .cm-issues .err", "title")
        assert f"line {BAD_LINE}" in page.inner_text("#issues")
        assert "1 problem" in page.inner_text("#save-state")
        page.locator("#editor").scroll_into_view_if_needed()
        shots(page, "instructor-sheet-editor-error-at-its-line")

        # A line typed above the mistake: the mark moves down with its line.
        page.click("#editor .cm-content")
        page.keyboard.press("Control+Home")
        page.keyboard.press("End")
        page.keyboard.press("Enter")
        page.keyboard.insert_text("# a comment")
        assert sheet_editor.marked_lines(page) == [BAD_LINE + 1]

        # Fixed and validated again: no mark is left.
        sheet_editor.type(page, SHEET.replace("rig: tractor", "rig: fractional"))
        page.click("#validate")
        page.wait_for_function("() => document.getElementById('save-state').textContent.startsWith('Valid')",
                               timeout=TIMEOUT_MS)
        assert sheet_editor.marked_lines(page) == []

        # The sheet format, from beside Validate: every key, metric and truth, the worked example among them.
        link = page.locator("#sheet-reference")
        assert link.is_visible()
        with context.expect_page() as opened:
            link.click()
        reference = opened.value
        reference.wait_for_selector("#reference table", timeout=TIMEOUT_MS)
        names = reference.eval_on_selector_all("#reference table code", "els => els.map((e) => e.textContent)")
        assert {"metric", "motor_gain", "scenarios", "answer_relative_error_pct"} <= set(names), names
        reference.locator("#reference h2", has_text="piece by piece").scroll_into_view_if_needed()
        shots(reference, "lab-sheet-reference-piece-by-piece")
        # Its links to its own tables lead there: "the table below" of metrics.
        reference.click("#reference a[href='#metrics']")
        reference.wait_for_function("() => Math.abs(document.getElementById('metrics').getBoundingClientRect().top) < 5",
                                    timeout=TIMEOUT_MS)
        assert errors == []
    finally:
        context.close()


def test_without_codemirror_the_page_edits_in_its_textarea_and_says_why(
        browser, editor_server, sheet_editor, shots, monkeypatch):
    # The server as on a machine where `npm ci` never ran: every CodeMirror module is a 503.
    monkeypatch.setattr(pages, "ESM", {name: "not-installed.js" for name in pages.ESM})
    context, page, errors = open_instructor_page(browser, editor_server)
    try:
        assert sheet_editor.kind(page) == "textarea"
        note = page.inner_text("#editor-note")
        assert "CodeMirror" in note and "npm ci" in note, note
        sheet_editor.type(page, SHEET)
        page.click("#validate")
        page.wait_for_selector("#gutter .err", timeout=TIMEOUT_MS)
        assert sheet_editor.marked_lines(page) == [BAD_LINE]
        shots(page, "instructor-sheet-editor-without-codemirror")
        assert errors == []
    finally:
        context.close()
