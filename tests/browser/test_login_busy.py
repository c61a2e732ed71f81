"""The page logs in through a login storm: a 503 with Retry-After is retried, the student gets in.

The server here checks one password at a time and queues none (``login_queue_max=0``), while another
client keeps logging in: the page's first try meets a 503, it says so and retries after Retry-After.
"""

from __future__ import annotations

import socket
import threading
import time

import httpx
import pytest
import uvicorn

from app.bootstrap import DEMO_FILE
from app.main import create_app
from app.settings import Settings

pytestmark = pytest.mark.browser

#: The storm the page meets is one of real password checks: the server's own argon2 parameters.
REAL_PASSWORD_HASH = True
TIMEOUT_MS = 30_000


@pytest.fixture
def busy_server(tmp_path):
    app = create_app(Settings(data_dir=tmp_path, demo=True, login_queue_max=0, login_hash_concurrency=1))
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    server = uvicorn.Server(uvicorn.Config(app, ws="websockets-sansio", log_level="warning", lifespan="on",
                                           timeout_graceful_shutdown=2))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    deadline = time.monotonic() + 60
    while not server.started and time.monotonic() < deadline:
        time.sleep(0.02)
    accounts = dict(line.split() for line in (tmp_path / DEMO_FILE).read_text().splitlines())
    yield f"http://127.0.0.1:{sock.getsockname()[1]}", accounts
    server.should_exit = True
    thread.join(timeout=30)


def test_the_page_retries_a_busy_login(browser, busy_server, shots):
    base, accounts = busy_server
    stop = threading.Event()
    busy: list[int] = []

    def keep_logging_in() -> None:  # the rest of the class, one login after another
        with httpx.Client(base_url=base + "/api/v1", timeout=30) as c:
            while not stop.is_set():
                r = c.post("/auth/login", json={"username": "instructor", "password": accounts["instructor"]})
                busy.append(r.status_code)

    others = [threading.Thread(target=keep_logging_in, daemon=True) for _ in range(3)]
    for t in others:
        t.start()
    context = browser.new_context()
    page = context.new_page()
    statuses: list[int] = []
    page.on("response", lambda r: statuses.append(r.status) if r.url.endswith("/auth/login") else None)
    try:
        page.goto(base + "/")
        page.wait_for_selector("#login-form", state="visible", timeout=TIMEOUT_MS)
        page.fill("input[name=username]", "student")
        page.fill("input[name=password]", accounts["student"])
        page.click("#login-form button[type=submit]")
        page.wait_for_function("() => document.getElementById('messages').textContent.includes('trying again')",
                               timeout=TIMEOUT_MS)
        shots(page, "login-busy")
        stop.set()  # the storm passes
        page.wait_for_selector("#bench", state="visible", timeout=TIMEOUT_MS)
    finally:
        stop.set()
        for t in others:
            t.join(timeout=30)
        context.close()
    assert statuses[0] == 503 and statuses[-1] == 200, statuses
    assert 200 in busy  # the others were really logging in meanwhile


def test_a_browser_that_logged_in_before_is_not_held_up_by_the_storm(browser, busy_server, shots):
    """Yesterday's browser brings its device cookie: its login has checks of its own, so the storm that
    fills the (here: zero-length) anonymous queue answers it no 503, and it is kept across the logout."""
    base, accounts = busy_server
    context = browser.new_context()
    page = context.new_page()
    statuses: list[int] = []
    page.on("response", lambda r: statuses.append(r.status) if r.url.endswith("/auth/login") else None)
    stop = threading.Event()

    def keep_logging_in() -> None:  # new devices, every one: each login forgets the cookies of the last
        with httpx.Client(base_url=base + "/api/v1", timeout=30) as c:
            while not stop.is_set():
                c.cookies.clear()
                c.post("/auth/login", json={"username": "instructor", "password": accounts["instructor"]})

    others = [threading.Thread(target=keep_logging_in, daemon=True) for _ in range(3)]
    try:
        page.goto(base + "/")
        page.wait_for_selector("#login-form", state="visible", timeout=TIMEOUT_MS)
        page.fill("input[name=username]", "student")
        page.fill("input[name=password]", accounts["student"])
        page.click("#login-form button[type=submit]")
        page.wait_for_selector("#bench", state="visible", timeout=TIMEOUT_MS)
        device = [c for c in context.cookies() if c["name"] == "dynolab_device"]
        assert device and device[0]["httpOnly"] and device[0]["path"] == "/api/v1/auth", device
        page.click("#logout")
        page.wait_for_selector("#login-form", state="visible", timeout=TIMEOUT_MS)
        for t in others:
            t.start()
        time.sleep(1.0)  # the storm is on
        page.fill("input[name=username]", "student")
        page.fill("input[name=password]", accounts["student"])
        page.click("#login-form button[type=submit]")
        page.wait_for_selector("#bench", state="visible", timeout=TIMEOUT_MS)
        shots(page, "login-known-device-in-a-storm")
    finally:
        stop.set()
        for t in others:
            t.join(timeout=30)
        context.close()
    assert statuses == [200, 200], statuses  # no 503 on the way, either time
