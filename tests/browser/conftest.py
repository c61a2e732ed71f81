"""The app on a real uvicorn with the demo accounts, and headless Debian Chromium.

Playwright drives ``/usr/bin/chromium`` (``playwright install`` cannot
download browsers here); CI installs the Debian package.
"""

from __future__ import annotations

import os
import shutil
import socket
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import pytest
import uvicorn

from app.bootstrap import DEMO_FILE
from app.main import create_app
from app.settings import Settings

CHROMIUM = os.environ.get("DYNOLAB_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]
LOGIN_TIMEOUT_MS = 20_000
OUT_DIR = Path(__file__).resolve().parents[2] / "out" / "browser"


@dataclass
class Bench:
    base_url: str
    app: object
    username: str
    password: str

    def log_in(self, page, username: str | None = None, password: str | None = None) -> None:
        """Log in at the bench's page (the demo student unless told) and wait for its rig, form and plots."""
        page.goto(self.base_url + "/")
        page.wait_for_selector("#login-form", state="visible", timeout=LOGIN_TIMEOUT_MS)
        page.fill("input[name=username]", username or self.username)
        page.fill("input[name=password]", password or self.password)
        page.click("#login-form button[type=submit]")
        page.wait_for_selector("#bench", state="visible", timeout=LOGIN_TIMEOUT_MS)
        page.wait_for_function("() => window.__bench.session && window.__bench.form && window.__bench.plots",
                               timeout=LOGIN_TIMEOUT_MS)


@contextmanager
def serve(data: Path, port: int = 0, **settings: object) -> Iterator[Bench]:
    """The app with the demo accounts on a real uvicorn on loopback (a free port unless given; a given one
    lets a test start it again where the page is), for as long as the block runs; ``settings`` override."""
    app = create_app(Settings(**{"data_dir": data, "demo": True, "tick_s": 0.02, **settings}))
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind(("127.0.0.1", port))
    port = sock.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(app, ws="websockets-sansio", log_level="warning", lifespan="on",
                                           timeout_graceful_shutdown=2))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True, name="uvicorn-bench")
    thread.start()
    deadline = time.monotonic() + 60
    while not server.started:
        if not thread.is_alive() or time.monotonic() > deadline:
            raise RuntimeError("the bench server did not start")
        time.sleep(0.02)
    # The demo student's password, as printed on first start and kept in data_dir.
    accounts = dict(line.split() for line in (data / DEMO_FILE).read_text().splitlines())
    try:
        yield Bench(f"http://127.0.0.1:{port}", app, "student", accounts["student"])
    finally:
        server.should_exit = True
        thread.join(timeout=30)


@pytest.fixture(scope="session")
def bench_server(tmp_path_factory) -> Iterator[Bench]:
    with serve(tmp_path_factory.mktemp("bench-data")) as bench:
        yield bench


@pytest.fixture(name="serve", scope="session")
def serve_fixture():
    return serve


class Browser:
    """Chromium for the tests. A new context has the bench's 3D view switched off (the student's own switch,
    kept in localStorage) unless the test is about the view: drawn by SwiftShader it costs a core while it is
    on the page, which is most of a browser test's time and slows every other test running beside it."""

    def __init__(self, chromium) -> None:
        self.chromium = chromium

    def new_context(self, *, view: bool = False, **options):
        context = self.chromium.new_context(**options)
        if not view:
            context.add_init_script("window.localStorage.setItem('dynolab.view', 'off')")
        return context


# One Chromium a module, not a session: Playwright's sync API keeps an event loop running in the main
# thread for as long as it is open, and a test after it that calls asyncio.run() (the stream tests, under
# pytest-xdist in the same worker) would find that loop and fail.
@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    if not shutil.which(CHROMIUM) and not Path(CHROMIUM).exists():
        raise RuntimeError(f"Chromium not found at {CHROMIUM}: install Debian's chromium package "
                           "(the CI set-up does) or set DYNOLAB_CHROMIUM")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        chromium = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        yield Browser(chromium)
        chromium.close()


@pytest.fixture
def shots(tmp_path):
    """``shots(page, name)`` saves a screenshot in the test's tmp_path and in out/browser/ (gitignored)."""
    OUT_DIR.mkdir(parents=True, exist_ok=True)

    def save(page, name: str, full_page: bool = False) -> Path:
        path = tmp_path / f"{name}.png"
        page.screenshot(path=str(path), full_page=full_page)
        shutil.copy(path, OUT_DIR / path.name)
        return path

    return save


class SheetEditor:
    """The instructor page's sheet editor as its user meets it, whichever backend it has (CodeMirror, or the
    textarea when CodeMirror is not installed): type into it, read it, and read which lines carry a mark."""

    def kind(self, page) -> str:
        return page.evaluate("() => window.__instructor.sheets.editor.kind")

    def text(self, page) -> str:
        return page.evaluate("() => window.__instructor.sheets.editor.text()")

    def type(self, page, text: str) -> None:
        """Replace the sheet with ``text`` as a paste would put it (typing key by key, the editor would indent
        each new line of the YAML itself)."""
        target = "#editor .cm-content" if self.kind(page) == "codemirror" else "#source"
        page.click(target)
        page.keyboard.press("Control+A")
        page.keyboard.insert_text(text)

    def marked_lines(self, page) -> list[int]:
        """The line numbers beside which a problem's mark is drawn (read from where each mark is on screen)."""
        if self.kind(page) == "textarea":
            return page.eval_on_selector_all("#gutter .err", "els => els.map(e => Number(e.dataset.line))")
        return page.evaluate("""() => {
            const top = (e) => Math.round(e.closest('.cm-gutterElement').getBoundingClientRect().top);
            const numbers = [...document.querySelectorAll('#editor .cm-lineNumbers .cm-gutterElement')]
              .filter((e) => e.textContent.trim() !== '');
            return [...document.querySelectorAll('#editor .cm-issues .err')].map((mark) => {
              const beside = numbers.find((n) => Math.abs(top(n) - top(mark)) <= 1);
              return beside ? Number(beside.textContent) : null;
            });
        }""")


@pytest.fixture
def sheet_editor() -> SheetEditor:
    return SheetEditor()
