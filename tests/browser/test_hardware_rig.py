"""A hardware rig in the browser: the instructor registers the emulated board and books it for the
student; the student chooses it on the bench, runs a session on it and sees live data and the loop's
jitter, on the same page as the simulator. Screenshots go to out/browser/ (look at them)."""

from __future__ import annotations

from collections.abc import Iterator

import httpx
import pytest

from app.bootstrap import DEMO_FILE

pytestmark = pytest.mark.browser

TIMEOUT_MS = 20_000


@pytest.fixture(scope="module")
def rig_server(serve, tmp_path_factory) -> Iterator[object]:
    data = tmp_path_factory.mktemp("rig-data")
    # The emulated board shares two cores with Chromium and the server (a real board has its own CPU):
    # a 100 ms pause of its process is the machine, not a board gone.
    with pytest.MonkeyPatch.context() as env:
        env.setenv("DYNOLAB_RIG_LINK_TIMEOUT_S", "0.5")
        env.setenv("DYNOLAB_RIG_ALLOWED_ADDRESSES", "127.0.0.1:1024-65535")  # the emulator's port: the kernel's
        with serve(data) as bench:
            bench.accounts = dict(line.split() for line in (data / DEMO_FILE).read_text().splitlines())
            yield bench


def _page(browser):
    context = browser.new_context(viewport={"width": 1400, "height": 900})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    return context, page, errors


def test_instructor_registers_and_books_then_the_student_runs_on_the_board(browser, rig_server, rig_emulator,
                                                                          shots):
    context, page, errors = _page(browser)
    try:
        rig_server.log_in(page, "instructor", rig_server.accounts["instructor"])
        page.goto(rig_server.base_url + "/instructor#rigs")
        page.wait_for_function("() => window.__instructor && window.__instructor.ready", timeout=TIMEOUT_MS)
        page.fill("#rig-name", "Bench 1")
        page.fill("#rig-address", rig_emulator.address)
        page.click("#register-rig button[type=submit]")
        row = page.locator("#rig-table tr[data-rig='Bench 1']")
        row.wait_for(timeout=TIMEOUT_MS)
        assert rig_emulator.address in row.inner_text() and "idle" in row.inner_text()
        # Book the slot that is on now for the demo student.
        page.select_option("#book-rig", label="Bench 1")
        page.wait_for_function("() => document.querySelector('#book-slot').options.length > 0", timeout=TIMEOUT_MS)
        page.select_option("#book-student", "student")
        page.select_option("#book-slot", index=0)
        page.click("#book-for button[type=submit]")
        page.wait_for_function("() => document.querySelector(\"#rig-table tr[data-rig='Bench 1']\")"
                               ".innerText.includes('booked now by student')", timeout=TIMEOUT_MS)
        shots(page, "instructor-rigs-booked", full_page=True)
        assert not errors, errors
    finally:
        context.close()

    context, page, errors = _page(browser)
    try:
        rig_server.log_in(page)
        option = page.locator("#backend option", has_text="Bench 1")
        assert option.count() == 1 and "(booked " in option.inner_text()
        page.select_option("#backend", label=option.inner_text())
        page.wait_for_selector("#slots-card:not([hidden]) #slots li[data-status=yours]", timeout=TIMEOUT_MS)
        assert page.is_disabled("#rig-kind")
        page.click("#new-session")
        page.wait_for_function("() => window.__bench.session && window.__bench.session.hardware", timeout=TIMEOUT_MS)
        page.click("#run")
        # Live data from the board on the same plots the simulator uses, and the jitter beside the run.
        page.wait_for_function("() => window.__bench.samples > 2000", timeout=TIMEOUT_MS)
        page.wait_for_function("() => document.querySelector('#link').innerText.includes('loop jitter p50')",
                               timeout=TIMEOUT_MS)
        text = page.inner_text("#link")
        assert "p99" in text and "missed deadlines" in text
        assert "running" in page.inner_text("#status")
        # Only what the board measures is drawn: no model traces (true θ, ω) and no brake-torque chart.
        charts = page.eval_on_selector_all("#plots .plot", "els => els.map(e => e.dataset.chart)")
        assert charts == ["angle", "speed", "control", "loadcell"], charts
        legends = page.inner_text("#plots")
        assert "(model)" not in legends and "encoder (measured)" in legends
        # The student's own code drives simulated rigs only: said, instead of an editor that would be refused.
        assert page.is_hidden("#my-code-details") and "simulated rig only" in page.inner_text("#my-code-on-board")
        shots(page, "bench-on-hardware-rig")
        page.click("#stop")
        page.wait_for_function("() => document.querySelector('#status').innerText.includes('stopped')",
                               timeout=TIMEOUT_MS)
        assert not errors, errors
    finally:
        context.close()


def test_the_student_works_a_lab_on_the_booked_board(browser, rig_server, rig_emulator, shots):
    """The lab page beside the sheet, on the hardware rig instead of the simulator: the same panel."""
    api = f"{rig_server.base_url}/api/v1"
    token = httpx.post(f"{api}/auth/token", data={"username": "instructor",
                                                   "password": rig_server.accounts["instructor"]}).json()
    teacher = httpx.Client(base_url=api, headers={"Authorization": f"Bearer {token['access_token']}"}, timeout=20)
    rig = next((r for r in teacher.get("/hardware").json()["data"] if r["name"] == "Bench 2"), None) or \
        teacher.post("/hardware", json={"name": "Bench 2", "address": rig_emulator.address}).json()
    slot = teacher.get(f"/hardware/{rig['id']}/slots").json()["data"][0]
    if slot["status"] == "free":
        assert teacher.post(f"/hardware/{rig['id']}/bookings", json={"starts_at": slot["starts_at"],
                                                                      "student": "student"}).status_code == 201
    teacher.close()
    context, page, errors = _page(browser)
    try:
        rig_server.log_in(page)
        page.goto(f"{rig_server.base_url}/labs/pid_tuning?on={rig['id']}")
        page.wait_for_function("() => window.__lab && window.__lab.ready && window.__lab.panel", timeout=TIMEOUT_MS)
        assert "on Bench 2" in page.inner_text("#rig-name")
        assert "(booked " in page.locator("#lab-backend option:checked").inner_text()
        page.click("#run")
        page.wait_for_function("() => window.__lab.panel.samples > 1000", timeout=TIMEOUT_MS)
        page.wait_for_function("() => document.querySelector('#link').innerText.includes('loop jitter p50')",
                               timeout=TIMEOUT_MS)
        assert "(model)" not in page.inner_text("#plot-area") and page.locator(".plot[data-chart=brake]").count() == 0
        shots(page, "lab-on-hardware-rig")
        page.click("#stop")
        assert not errors, errors
    finally:
        context.close()
