"""A real uvicorn on loopback, on SQLite and on the machine's PostgreSQL.

``live_server`` starts ``create_app(Settings(...))`` in a thread on a free
port; the API is then used over HTTP and WebSockets exactly as a browser or
a script would. The PostgreSQL database gets a schema of its own per run,
dropped afterwards, so reruns start clean.
"""

from __future__ import annotations

import asyncio
import os
import socket
import threading
import time
import uuid
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import httpx
import orjson
import pytest
import uvicorn
from sqlalchemy import create_engine, text
from websockets.asyncio.client import connect

from app import bootstrap
from app.main import create_app
from app.server_cli import uvicorn_options
from app.settings import Settings

PASSWORD = "correct-horse-battery"
PG_ADMIN_URL = os.environ.get("DYNOLAB_TEST_PG", "postgresql+psycopg://postgres@127.0.0.1:5432/test")


@pytest.fixture(scope="session")
def postgres_url() -> Iterator[str]:
    """A fresh schema in the ``test`` database, dropped at the end."""
    schema = f"dynolab_test_{uuid.uuid4().hex[:12]}"
    engine = create_engine(PG_ADMIN_URL, isolation_level="AUTOCOMMIT")
    try:
        with engine.connect() as conn:
            conn.execute(text(f'CREATE SCHEMA "{schema}"'))
    except Exception as exc:  # the machine's PostgreSQL is part of the test set-up
        engine.dispose()
        if os.environ.get("DYNOLAB_TEST_NO_POSTGRES"):
            pytest.skip(f"PostgreSQL not reachable: {exc}")
        raise RuntimeError(f"PostgreSQL at {PG_ADMIN_URL} is needed for these tests "
                           f"(set DYNOLAB_TEST_NO_POSTGRES=1 to skip them): {exc}") from exc
    yield f"{PG_ADMIN_URL}?options=-csearch_path%3D{schema}"
    with engine.connect() as conn:
        conn.execute(text(f'DROP SCHEMA "{schema}" CASCADE'))
    engine.dispose()


@dataclass
class LiveServer:
    app: Any
    base_url: str
    settings: Settings
    password: str = PASSWORD

    @property
    def api(self) -> str:
        return self.base_url + "/api/v1"

    @property
    def ws_api(self) -> str:
        return self.api.replace("http://", "ws://", 1)

    def add_user(self, name: str, role: str = "student", course: str | None = "c1") -> str:
        name = f"{name}-{uuid.uuid4().hex[:6]}"
        with self.app.state.db.session() as db:
            bootstrap.add_user(db, name, PASSWORD, role, course)
        return name

    def client(self) -> httpx.Client:
        return httpx.Client(base_url=self.api, timeout=20.0)

    def bearer(self, name: str) -> dict[str, str]:
        """Authorization header of a fresh bearer token for ``name``."""
        with self.client() as c:
            r = c.post("/auth/token", data={"username": name, "password": PASSWORD})
            assert r.status_code == 200, r.text
            return {"Authorization": f"Bearer {r.json()['access_token']}"}

    def token(self, name: str) -> str:
        return self.bearer(name)["Authorization"].split(" ", 1)[1]

    def ticket(self, token: str) -> str:
        """A one-use WebSocket ticket of the login of bearer ``token`` (what a script sends as ``?ticket=``)."""
        with self.client() as c:
            r = c.post("/auth/ws-ticket", headers={"Authorization": f"Bearer {token}"})
            assert r.status_code == 201, r.text
            return r.json()["ticket"]

    def stream_url(self, sid: str, token: str, query: str = "") -> str:
        """Session ``sid``'s stream with a fresh ticket of ``token``'s login: one URL opens one socket."""
        return f"{self.ws_api}/sessions/{sid}/stream?ticket={self.ticket(token)}" + (f"&{query}" if query else "")

    def user_client(self, role: str = "student", course: str | None = "c1",
                    name: str = "u") -> tuple[str, httpx.Client]:
        """A new user and an httpx client authenticated as them by bearer token."""
        username = self.add_user(name, role, course)
        c = self.client()
        c.headers.update(self.bearer(username))
        return username, c


def start_server(settings: Settings) -> tuple[LiveServer, uvicorn.Server, threading.Thread]:
    app = create_app(settings)
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind(("127.0.0.1", 0))
    port = sock.getsockname()[1]
    options = {**uvicorn_options(app.state.settings), "timeout_graceful_shutdown": 2}
    config = uvicorn.Config(app, log_level="warning", lifespan="on", **options)
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True, name="uvicorn-test")
    thread.start()
    deadline = time.monotonic() + 60
    while not server.started:
        if not thread.is_alive() or time.monotonic() > deadline:
            raise RuntimeError("the test server did not start")
        time.sleep(0.02)
    return LiveServer(app=app, base_url=f"http://127.0.0.1:{port}", settings=app.state.settings), server, thread


def stop_server(server: uvicorn.Server, thread: threading.Thread) -> None:
    server.should_exit = True
    thread.join(timeout=30)
    assert not thread.is_alive(), "the test server did not stop"


def make_settings(tmp: Path, database_url: str | None = None, **overrides: Any) -> Settings:
    # No free-space floor and a small disk reserve: the suite must not depend on (or eat) the machine's disk.
    # No grading worker process unless a test asks for one (SERVER_SETTINGS): each costs a spawn and a warm-up.
    base = {"data_dir": tmp, "database_url": database_url, "demo": False, "tick_s": 0.02,
            "disk_free_floor_bytes": 0, "disk_reserve_bytes": 1 << 20, "grading_workers": 0}
    return Settings(**{**base, **overrides})


@pytest.fixture(scope="module", params=["sqlite", "postgres"])
def live_server(request, tmp_path_factory) -> Iterator[LiveServer]:
    """The app on a real uvicorn, once per module per database."""
    url = request.getfixturevalue("postgres_url") if request.param == "postgres" else None
    overrides = getattr(request.module, "SERVER_SETTINGS", {})
    settings = make_settings(tmp_path_factory.mktemp(f"data-{request.param}"), url, **overrides)
    live, server, thread = start_server(settings)
    yield live
    stop_server(server, thread)


@pytest.fixture(scope="module")
def sqlite_server(tmp_path_factory, request) -> Iterator[LiveServer]:
    """The app on a real uvicorn with SQLite only, for tests whose point is not the database."""
    overrides = getattr(request.module, "SERVER_SETTINGS", {})
    live, server, thread = start_server(make_settings(tmp_path_factory.mktemp("data"), **overrides))
    yield live
    stop_server(server, thread)



@pytest.fixture
def start_live() -> Iterator[Any]:
    """``start_live(settings)``: another real server (e.g. a second worker on one database), stopped after the
    test; ``live.shut_down()`` stops it before that, as an operator's Ctrl-C does."""
    started: list[tuple[uvicorn.Server, threading.Thread]] = []

    def start(settings: Settings) -> LiveServer:
        live, server, thread = start_server(settings)
        started.append((server, thread))
        live.shut_down = lambda: stop_server(server, thread)  # type: ignore[attr-defined]
        return live

    yield start
    for server, thread in reversed(started):
        if thread.is_alive():
            stop_server(server, thread)


@pytest.fixture(name="make_settings")
def make_settings_fixture():
    return make_settings


def add_users_fast(live: LiveServer, prefix: str, n: int, course: str = "c1") -> list[str]:
    """``n`` students sharing one password hash (one argon2 hash, not ``n``), for storm tests."""
    from app.models import User
    from app.security import hash_password

    password_hash = hash_password(PASSWORD)
    names = [f"{prefix}-{uuid.uuid4().hex[:6]}-{i}" for i in range(n)]
    with live.app.state.db.session() as db:
        course_id = bootstrap.add_user(db, names[0], PASSWORD, "student", course).course_id
        db.add_all([User(username=name, password_hash=password_hash, role="student", course_id=course_id)
                    for name in names[1:]])
    return names


@pytest.fixture(name="add_users_fast")
def add_users_fast_fixture():
    return add_users_fast


# Helpers as fixtures (the test modules are imported with --import-mode=importlib).

async def collect_frames(url: str, *, until_samples: int | None = None, seconds: float = 5.0,
                         **connect_kwargs: Any) -> list[dict[str, Any]]:
    """Frames from ``url`` until ``until_samples`` samples (or ``seconds``) have arrived."""
    frames: list[dict[str, Any]] = []
    got = 0
    async with connect(url, max_size=None, **connect_kwargs) as ws:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline and (until_samples is None or got < until_samples):
            try:
                raw = await asyncio.wait_for(ws.recv(), timeout=max(0.01, deadline - time.monotonic()))
            except TimeoutError:
                break
            frame = orjson.loads(raw)
            frames.append(frame)
            if frame["type"] == "samples":
                got += len(frame["data"][frame["columns"][0]])
    return frames


def sample_frames(frames: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [f for f in frames if f["type"] == "samples"]


def wait_for(predicate, timeout: float = 30.0, interval: float = 0.05):
    """``predicate()``'s first truthy value. The timeout bounds only a failure (a passing wait returns as soon
    as the condition holds), so it is long enough for a loaded 2-core machine; a test that asserts how soon
    something happens says so with its own timeout."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(interval)
    raise AssertionError("condition not met in time")


@pytest.fixture
def frames_of():
    """``frames_of(url, until_samples=..., seconds=...)``: the frames of one stream, run to completion."""
    return lambda url, **kw: asyncio.run(collect_frames(url, **kw))


@pytest.fixture(name="collect_frames")
def collect_frames_fixture():
    """The coroutine itself, for tests that run other things while a stream collects."""
    return collect_frames


@pytest.fixture(name="wait_for")
def wait_for_fixture():
    return wait_for
