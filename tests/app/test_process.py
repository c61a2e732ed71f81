"""`dynolab serve` as its own process: first start, the CLI, a slow client's memory, and SIGKILL."""

from __future__ import annotations

import asyncio
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx
import numpy as np
import pytest
from websockets.asyncio.client import connect

DYNOLAB = [sys.executable, "-c", "import sys; from app.cli import main; sys.exit(main())"]
ROOT = Path(__file__).resolve().parents[2]
PASSWORD = "a-long-password"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _env(data_dir: Path, **extra: str) -> dict[str, str]:
    # The server's settings come from this test alone; sim's own variables (its kernel cache) pass.
    env = {k: v for k, v in os.environ.items() if not k.startswith("DYNOLAB_") or k == "DYNOLAB_NUMBA_CACHE"}
    return {**env, "DYNOLAB_DATA_DIR": str(data_dir), "DYNOLAB_DEMO": "0", "PYTHONUNBUFFERED": "1", **extra}


def _cli(data_dir: Path, *args: str, stdin: str = "", **env: str) -> subprocess.CompletedProcess:
    return subprocess.run([*DYNOLAB, *args], input=stdin, capture_output=True, text=True, cwd=ROOT,
                          env=_env(data_dir, **env), timeout=120)


class Served:
    def __init__(self, data_dir: Path, **env: str):
        self.port = _free_port()
        self.log = data_dir.parent / f"serve-{self.port}.log"
        self._log_file = open(self.log, "w")
        self.proc = subprocess.Popen([*DYNOLAB, "serve", "--port", str(self.port), "--log-level", "warning"],
                                     cwd=ROOT, env=_env(data_dir, **env), stdout=self._log_file,
                                     stderr=subprocess.STDOUT)
        self.base = f"http://127.0.0.1:{self.port}"
        deadline = time.monotonic() + 90
        while True:
            try:
                if httpx.get(self.base + "/api/v1/auth/me", timeout=1).status_code == 401:
                    break
            except httpx.HTTPError:
                pass
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.stop()
                raise RuntimeError("dynolab serve did not come up:\n" + self.log.read_text())
            time.sleep(0.1)

    def output(self) -> str:
        return self.log.read_text()

    def rss_kb(self) -> int:
        for line in Path(f"/proc/{self.proc.pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
        raise AssertionError("no VmRSS")

    @contextmanager
    def client(self, username: str, password: str = PASSWORD) -> Iterator[httpx.Client]:
        with httpx.Client(base_url=self.base + "/api/v1", timeout=20) as c:
            r = c.post("/auth/token", data={"username": username, "password": password})
            assert r.status_code == 200, r.text
            c.headers["Authorization"] = f"Bearer {r.json()['access_token']}"
            yield c

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log_file.close()

    def kill(self) -> None:
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(timeout=30)
        self._log_file.close()


def test_first_start_creates_a_demo_course_and_says_how_to_log_in(tmp_path):
    data = tmp_path / "var"
    served = Served(data, DYNOLAB_DEMO="1")
    try:
        out = served.output()
        assert "demo course" in out and "log in as" in out and "student" in out
        accounts = dict(line.split() for line in (data / "demo-accounts.txt").read_text().splitlines())
        assert set(accounts) == {"instructor", "student"}
        assert oct((data / "demo-accounts.txt").stat().st_mode & 0o777) == "0o600"
        for name, password in accounts.items():
            with served.client(name, password) as c:
                me = c.get("/auth/me").json()
                assert me["role"] == name and me["course"] == "demo"
    finally:
        served.stop()
    # A second start finds users and makes no new demo accounts.
    again = Served(data, DYNOLAB_DEMO="1")
    try:
        assert "demo course" not in again.output()
    finally:
        again.stop()


def test_user_add_reads_the_password_from_stdin(tmp_path):
    data = tmp_path / "var"
    r = _cli(data, "user", "add", "carol", "--role", "instructor", "--course", "ME301", stdin=PASSWORD + "\n")
    assert r.returncode == 0, r.stderr
    assert "carol" in r.stdout and "ME301" in r.stdout
    dup = _cli(data, "user", "add", "carol", "--role", "student", stdin=PASSWORD + "\n")
    assert dup.returncode == 1 and "already" in dup.stderr
    short = _cli(data, "user", "add", "dave", "--role", "student", stdin="short\n")
    assert short.returncode == 1 and "password" in short.stderr
    served = Served(data)
    try:
        with served.client("carol") as c:
            assert c.get("/auth/me").json() == {"id": 1, "username": "carol", "role": "instructor",
                                                "course": "ME301"}
    finally:
        served.stop()


def test_serve_binds_loopback_by_default():
    from app.cli import build_parser
    from app.settings import Settings

    args = build_parser().parse_args(["serve"])
    assert args.host is None and args.port is None
    defaults = Settings.model_fields
    assert defaults["host"].default == "127.0.0.1" and defaults["port"].default == 8000
    assert str(defaults["data_dir"].default) == "var"


def test_make_run_takes_the_port_it_is_given(tmp_path):
    """A student whose port 8000 is taken types `make run PORT=…` and finds the lab there."""
    port = _free_port()
    proc = subprocess.Popen(["make", "--no-print-directory", "run", f"PORT={port}"], cwd=ROOT,
                            env=_env(tmp_path / "var"), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        deadline, status = time.monotonic() + 90, None
        while status is None and proc.poll() is None and time.monotonic() < deadline:
            try:
                status = httpx.get(f"http://127.0.0.1:{port}/api/v1/auth/me", timeout=1).status_code
            except httpx.HTTPError:
                time.sleep(0.2)
        assert status == 401  # the lab's API, asking who is there
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=30)


@pytest.fixture
def served_with_student(tmp_path):
    data = tmp_path / "var"
    assert _cli(data, "user", "add", "sam", "--role", "student", stdin=PASSWORD + "\n").returncode == 0
    served = Served(data)
    yield served, data
    served.stop()


def test_a_client_that_stops_reading_does_not_grow_the_server(served_with_student):
    served, _ = served_with_student
    with served.client("sam") as c:
        fast = {"rig": "fractional", "run": True, "recording": True, "setup": {"rig": {"sample_period_s": 1e-4}}}
        sid = c.post("/sessions", json=fast).json()["id"]
        ticket = c.post("/auth/ws-ticket").json()["ticket"]
        sock = socket.socket()
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        sock.connect(("127.0.0.1", served.port))

        async def stall() -> tuple[int, int, int]:
            url = f"ws://127.0.0.1:{served.port}/api/v1/sessions/{sid}/stream?ticket={ticket}"
            async with connect(url, sock=sock, max_queue=1, compression=None, close_timeout=1) as ws:
                await ws.recv()
                await asyncio.sleep(1.0)
                before = served.rss_kb()
                samples0 = c.get(f"/sessions/{sid}").json()["samples"]
                await asyncio.sleep(6.0)  # 60 000 samples ≈ 17 MB of JSON the client never reads
                return before, served.rss_kb(), c.get(f"/sessions/{sid}").json()["samples"] - samples0

        try:
            before, after, produced = asyncio.run(stall())
        finally:
            sock.close()
        assert produced > 50_000  # the rig kept real time (10 kHz) all along
        assert after - before < 8_000, f"server RSS grew {after - before} kB while a client stalled"


def test_sigkill_during_a_recording_loses_at_most_the_last_second(served_with_student):
    served, data = served_with_student
    with served.client("sam") as c:
        sid = c.post("/sessions", json={"rig": "fractional", "name": "crash", "run": True,
                                        "recording": True}).json()["id"]
        started = time.monotonic()
        time.sleep(3.0)
        seen = c.get(f"/sessions/{sid}").json()["samples"]
        ran_s = time.monotonic() - started
        served.kill()
    assert served.proc.returncode == -signal.SIGKILL

    restarted = Served(data)
    try:
        with restarted.client("sam") as c:
            s = c.get(f"/sessions/{sid}").json()
            assert s["status"] == "stopped" and "server stopped" in s["message"]
            assert s["samples"] >= seen
            assert s["samples"] >= (ran_s - 1.0) / 1e-3
            text = c.get(f"/sessions/{sid}/recording.csv").text
            rows = [ln for ln in text.splitlines() if not ln.startswith("#")][1:]
            assert len(rows) == s["samples"]
            table = np.array([r.split(",") for r in rows], dtype=float)
            assert np.array_equal(table[:, 0], np.arange(len(rows)))
            assert np.all(table[:, 1] == 0)  # one segment: the server's death did not restart t
            assert np.allclose(np.diff(table[:, 2]), 1e-3, atol=1e-9)
            assert "restart" in text
            # The session runs again (its rig from rest), appending to the same recording.
            assert c.patch(f"/sessions/{sid}", json={"action": "run"}).json()["status"] == "running"
            time.sleep(0.5)
            assert c.patch(f"/sessions/{sid}", json={"action": "stop"}).json()["samples"] > s["samples"]
            # From rest, t restarts at 0: the CSV says so with a new segment where the run began.
            text = c.get(f"/sessions/{sid}/recording.csv").text
            assert f"segment 1: samples {s['samples']}.." in text and "a run from rest" in text
    finally:
        restarted.stop()
