"""A full disk (issue 9, item 7), on a real 40 MB tmpfs as the data directory:
recordings hold whole rows only, the rigs stop with a message saying what
was kept, logins and reads go on, and a free-space floor refuses new runs
before the disk fills."""

from __future__ import annotations

import errno
import io
import logging
import os
import re
import subprocess
import time

import numpy as np
import pytest

from app.live.recording import Recording
from app.live.session import recorded_columns
from sim.rigs import RIGS

from .conftest import make_settings, start_server, stop_server

MB = 1_000_000
FRACTIONAL = RIGS["fractional"]
ROW_BYTES = {"fractional": 8 * len(recorded_columns(FRACTIONAL, FRACTIONAL.settings.defaults()))}


@pytest.fixture
def disk(tmp_path):
    """A 40 MB tmpfs of our own (root only: skipped elsewhere)."""
    mountpoint = tmp_path / "disk"
    mountpoint.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=40m,mode=0700", "tmpfs", str(mountpoint)],
                          capture_output=True, text=True)
    if done.returncode:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.strip()}")
    try:
        yield mountpoint
    finally:
        subprocess.run(["umount", "-l", str(mountpoint)], check=True)


def free_bytes(path) -> int:
    st = os.statvfs(path)
    return st.f_bavail * st.f_frsize


def fill(path, leave_bytes: int):
    """A filler file that leaves about ``leave_bytes`` free."""
    filler = path / "filler"
    fd = os.open(filler, os.O_WRONLY | os.O_CREAT, 0o600)
    try:
        os.posix_fallocate(fd, 0, max(0, free_bytes(path) - leave_bytes))
    finally:
        os.close(fd)
    return filler


def wait_for(predicate, timeout_s: float, interval_s: float = 0.1):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(interval_s)
    raise AssertionError("condition not met in time")


def csv_t(text: str) -> np.ndarray:
    lines = [line for line in text.splitlines() if not line.startswith("#")]
    data = np.loadtxt(io.StringIO("\n".join(lines)), delimiter=",", skiprows=1, ndmin=2)
    return data[:, lines[0].split(",").index("t [s]")]


def test_a_write_the_disk_cannot_take_leaves_whole_rows_and_a_torn_tail_is_trimmed(disk):
    fill(disk, 100_000)
    columns = tuple(f"c{i}" for i in range(14))
    rec = Recording.create(disk / "rec", columns, {})
    rows = np.arange(1000 * 14, dtype=np.float64).reshape(1000, 14)  # 112 kB: more than the disk has
    with pytest.raises(OSError) as full:
        rec.append(rows)
    assert full.value.errno == errno.ENOSPC
    assert rec.count == 0 and rec.path.stat().st_size == 0  # the part that fitted was taken back
    rec.append(rows[:10])
    assert rec.count == 10 and rec.path.stat().st_size == 10 * rec.row_bytes
    np.testing.assert_array_equal(rec.read(0, 10), rows[:10])
    rec.close()
    with open(rec.path, "ab") as fh:  # a crash mid-row
        fh.write(b"\x01\x02\x03")
    again = Recording(disk / "rec", columns)
    assert again.count == 10 and again.path.stat().st_size == 10 * again.row_bytes
    np.testing.assert_array_equal(again.read(0, 10), rows[:10])
    again.close()


def test_a_full_disk_stops_the_rigs_with_a_message_and_the_server_goes_on(disk):
    settings = make_settings(disk, disk_free_floor_bytes=2 * MB, disk_reserve_bytes=4 * MB,
                             storage_quota_per_student_bytes=0)
    live, server, thread = start_server(settings)
    try:
        assert (disk / "disk-reserve").stat().st_size == 4 * MB
        (a_name, a), (_b_name, b) = live.user_client(name="a"), live.user_client(name="b")
        filler = fill(disk, 9 * MB)
        # 1.04 MB/s each, recording from the start.
        fast = {"rig": "fractional", "run": True, "recording": True, "setup": {"rig": {"sample_period_s": 1e-4}}}
        sessions = [(a, a.post("/sessions", json=fast).json()["id"]) for _ in range(2)]
        sessions.append((b, b.post("/sessions", json=fast).json()["id"]))  # another student's rig

        def all_stopped():
            states = [c.get(f"/sessions/{sid}").json() for c, sid in sessions]
            return states if all(s["status"] != "running" for s in states) else None

        states = wait_for(all_stopped, timeout_s=30)
        for (c, sid), s in zip(sessions, states):
            assert s["status"] == "stopped", s
            found = re.fullmatch(r"Stopped: the server's disk is full; your recording is kept up to "
                                 r"t = (\d+\.\d{3}) s\.", s["message"])
            assert found, s["message"]
            n = s["samples"]
            assert n > 1000
            assert (disk / "recordings" / sid / "samples.f64").stat().st_size == n * ROW_BYTES["fractional"]
            r = c.get(f"/sessions/{sid}/recording.csv")  # reads work
            assert r.status_code == 200
            t = csv_t(r.text)
            assert len(t) == n and np.all(np.diff(t) > 0)  # no row torn, no time going back
            assert abs(t[-1] - float(found.group(1))) < 1e-3
        # Logins, lists and new sessions still work; runs are refused until there is room again.
        assert live.bearer(a_name)
        assert a.get("/sessions").json()["count"] == 2
        refused = b.patch(f"/sessions/{sessions[2][1]}", json={"action": "run"})
        assert refused.status_code == 507 and refused.json()["error"]["code"] == "disk_full", refused.text
        assert "disk is full" in refused.json()["error"]["message"]
        assert b.get("/storage").json()["disk_ok"] is False
        created = b.post("/sessions", json={"rig": "fractional"})
        assert created.status_code == 201, created.text
        filler.unlink()
        # The reserve is taken back within a second or two, and rigs may run again.
        wait_for(lambda: b.patch(f"/sessions/{sessions[2][1]}", json={"action": "run"}).status_code == 200, 10)
        assert b.patch(f"/sessions/{sessions[2][1]}", json={"action": "stop"}).status_code == 200
        kept = {sid: c.get(f"/sessions/{sid}").json()["samples"] for c, sid in sessions}
        a.close()
    finally:
        stop_server(server, thread)
    # After a restart every recording is read back whole, as long as it was reported.
    live, server, thread = start_server(settings)
    try:
        with live.client() as c:
            c.headers.update(b.headers)
            for sid, n in kept.items():
                if sid == sessions[2][1]:
                    assert c.get(f"/sessions/{sid}").json()["samples"] == n
        for sid, n in kept.items():
            size = (disk / "recordings" / sid / "samples.f64").stat().st_size
            assert size == n * ROW_BYTES["fractional"]
        b.close()
    finally:
        stop_server(server, thread)


def test_below_the_free_space_floor_new_runs_are_refused_with_507(disk):
    settings = make_settings(disk, disk_free_floor_bytes=8 * MB, disk_reserve_bytes=2 * MB)
    live, server, thread = start_server(settings)
    try:
        name, c = live.user_client()
        sid = c.post("/sessions", json={"rig": "fractional"}).json()["id"]
        fill(disk, 5 * MB)
        r = c.patch(f"/sessions/{sid}", json={"action": "run"})
        assert r.status_code == 507, r.text
        error = r.json()["error"]
        assert error["code"] == "disk_full" and error["field"] == "action" and "nearly full" in error["message"]
        r = c.post("/sessions", json={"rig": "fractional", "run": True, "recording": True})
        assert r.status_code == 507 and c.get("/sessions").json()["count"] == 1
        assert c.get("/storage").json()["disk_ok"] is False
        assert live.bearer(name)  # logins go on
        c.close()
    finally:
        stop_server(server, thread)


class _Lines(logging.Handler):
    """Every record the server logs, as the lines a log file would get (traceback included)."""

    def __init__(self):
        super().__init__(logging.DEBUG)
        self.setFormatter(logging.Formatter("%(name)s %(levelname)s %(message)s"))
        self.lines: list[str] = []

    def emit(self, record):
        self.lines += self.format(record).splitlines()


def test_a_database_that_meets_a_full_disk_answers_507_and_logs_one_line(disk):
    # No reserve and no floor: SQLite itself meets the full disk ("database or disk is full").
    settings = make_settings(disk, disk_free_floor_bytes=0, disk_reserve_bytes=0)
    live, server, thread = start_server(settings)
    lines = _Lines()
    loggers = [logging.getLogger(n) for n in ("uvicorn", "uvicorn.error", "app", "fastapi", "starlette")]
    try:
        name, c = live.user_client()
        for logger in loggers:
            logger.addHandler(lines)
        filler = fill(disk, 0)
        answers = [c.post("/sessions", json={"rig": "fractional", "name": "x" * 60}) for _ in range(3)]
        with live.client() as anon:  # a login writes only to the database
            answers += [anon.post("/auth/token", data={"username": name, "password": live.password})
                        for _ in range(3)]
        refused = [r for r in answers if r.status_code == 507]
        assert refused, [r.status_code for r in answers]
        for r in refused:
            assert r.json()["error"]["code"] == "disk_full" and "disk is full" in r.json()["error"]["message"]
        # One line each, no traceback: the client was told, and the operator needs the fact, not a stack.
        assert not [ln for ln in lines.lines if "Traceback" in ln or "Exception in ASGI" in ln], lines.lines
        assert len(lines.lines) == len(refused) and all("disk full on POST" in ln for ln in lines.lines), lines.lines
        assert any(ln.endswith("database or disk is full") for ln in lines.lines), "SQLite's own error was met"
        filler.unlink()
        assert c.post("/sessions", json={"rig": "fractional"}).status_code == 201
        c.close()
    finally:
        for logger in loggers:
            logger.removeHandler(lines)
        stop_server(server, thread)
