"""Recording on demand (issue 19, item 3): a bench session plots and streams without writing to disk until
the student presses Record; the storage says how many minutes of recording the quota has left; the CSV
gives a window, a choice of columns and times rounded to the sample period."""

from __future__ import annotations

import asyncio
import csv
import io
import re

import pytest

from app.live.session import recorded_columns
from sim.rigs import RIGS

FRACTIONAL = RIGS["fractional"]
# The default (PID) rig records its 13 signals: 104 B a sample, 104 kB/s at 1 kHz.
ROW_B = 8 * len(recorded_columns(FRACTIONAL, FRACTIONAL.settings.defaults()))
DT_S = 1e-3
QUOTA_B = 50_000_000
SERVER_SETTINGS = {"storage_quota_per_student_bytes": QUOTA_B, "disk_free_floor_bytes": 0}


@pytest.fixture
def student(sqlite_server):
    _, c = sqlite_server.user_client()
    yield c
    for s in c.get("/sessions").json()["data"]:
        c.delete(f"/sessions/{s['id']}")
    c.close()


def _samples_file_bytes(server, sid: str) -> int:
    return (server.settings.recordings_dir / sid / "samples.f64").stat().st_size


def _read(text: str) -> tuple[list[str], list[str], list[list[str]]]:
    comments = [ln[2:] for ln in text.splitlines() if ln.startswith("# ")]
    rows = list(csv.reader(io.StringIO("\n".join(ln for ln in text.splitlines() if not ln.startswith("#")))))
    return comments, rows[0], rows[1:]


def test_a_bench_session_writes_to_disk_only_while_record_is_on(sqlite_server, wait_for, collect_frames):
    name, student = sqlite_server.user_client()
    created = student.post("/sessions", json={"rig": "fractional", "run": True}).json()
    sid = created["id"]
    get = lambda: student.get(f"/sessions/{sid}").json()  # noqa: E731
    assert created["recording"] is False
    # Off: the rig runs and streams, and nothing reaches the disk.
    frames = asyncio.run(collect_frames(sqlite_server.stream_url(sid, sqlite_server.token(name), "columns=t&from=0"),
                                        until_samples=300))
    assert sum(len(f["data"]["t"]) for f in frames if f["type"] == "samples") >= 300
    off = wait_for(lambda: (s := get())["samples"] >= 300 and s)
    assert (off["recorded_samples"], off["recorded_bytes"], _samples_file_bytes(sqlite_server, sid)) == (0, 0, 0)
    assert student.get("/storage").json()["used_bytes"] == 0

    on = student.patch(f"/sessions/{sid}", json={"recording": True}).json()
    assert on["recording"] is True
    grown = wait_for(lambda: (s := get())["recorded_samples"] >= 500 and s)
    assert _samples_file_bytes(sqlite_server, sid) >= 500 * ROW_B
    assert student.get("/storage").json()["used_bytes"] >= 500 * ROW_B

    stopped = student.patch(f"/sessions/{sid}", json={"recording": False}).json()
    kept = stopped["recorded_bytes"]
    assert kept >= grown["recorded_bytes"]
    made = stopped["samples"]
    wait_for(lambda: get()["samples"] >= made + 300)  # the rig goes on ...
    assert _samples_file_bytes(sqlite_server, sid) == kept == get()["recorded_bytes"]  # ... the file does not

    # The CSV holds the one recorded stretch, numbered by the rig's own sample index.
    _, header, rows = _read(student.get(f"/sessions/{sid}/recording.csv").text)
    index = [int(r[0]) for r in rows]
    assert len(rows) * ROW_B == kept
    assert off["samples"] <= index[0] <= on["samples"] and index == list(range(index[0], index[0] + len(rows)))
    student.delete(f"/sessions/{sid}")
    student.close()


def test_the_storage_says_minutes_left_at_the_rate_of_what_records(student, wait_for):
    idle = student.post("/sessions", json={"rig": "fractional", "run": True}).json()
    assert idle["recording_bytes_per_s"] == pytest.approx(ROW_B / DT_S)  # 104 kB/s, were it recording
    storage = student.get("/storage").json()
    assert (storage["recording_bytes_per_s"], storage["minutes_left"]) == (0.0, None)

    sid = student.post("/sessions", json={"rig": "fractional", "run": True, "recording": True}).json()["id"]
    wait_for(lambda: student.get(f"/sessions/{sid}").json()["recorded_samples"] >= 100)
    storage = student.get("/storage").json()
    assert storage["recording_bytes_per_s"] == pytest.approx(104_000.0)  # B/s: one rig, 13 columns, 1 kHz
    left_b = QUOTA_B - storage["used_bytes"]
    assert storage["minutes_left"] == pytest.approx(left_b / 104_000.0 / 60, rel=1e-6)
    assert 7.0 < storage["minutes_left"] < 8.1  # 50 MB at 104 kB/s: 8.0 min, less what is used

    student.patch(f"/sessions/{sid}", json={"action": "stop"})
    assert student.get("/storage").json()["minutes_left"] is None  # a stopped rig fills nothing


def test_the_csv_takes_a_segment_a_span_of_t_and_columns_with_t_rounded(student, wait_for):
    sid = student.post("/sessions", json={"rig": "fractional", "run": True, "recording": True}).json()["id"]
    get = lambda: student.get(f"/sessions/{sid}").json()  # noqa: E731
    wait_for(lambda: get()["samples"] >= 400)
    reset_at = student.patch(f"/sessions/{sid}", json={"action": "reset"}).json()["samples"]
    wait_for(lambda: get()["samples"] >= reset_at + 400)
    student.patch(f"/sessions/{sid}", json={"action": "stop"})
    url = f"/sessions/{sid}/recording.csv"

    _, header, rows = _read(student.get(url).text)
    assert {r[1] for r in rows} == {"0", "1"}
    # Every t as the sample period's digits (1 ms: at most 3 decimals), never 0.009000000000000001.
    assert all(re.fullmatch(r"\d+\.\d{1,3}", r[2]) for r in rows), [r[2] for r in rows if len(r[2]) > 6][:3]
    assert "0.009" in {r[2] for r in rows}

    comments, header, rows = _read(student.get(url, params={"segment": 1, "columns": "t,velocity"}).text)
    assert header == ["index", "segment", "t [s]", "velocity [rad/s]"]
    assert {r[1] for r in rows} == {"1"} and float(rows[0][2]) < 0.05 and int(rows[0][0]) >= reset_at - 100
    assert any("columns t, velocity" in c for c in comments)

    _, _, rows = _read(student.get(url, params={"segment": 0, "from_s": 0.1, "to_s": 0.2}).text)
    t = [float(r[2]) for r in rows]
    assert (t[0], t[-1], len(t)) == (0.1, 0.2, 101)  # 0.1 s to 0.2 s at 1 ms, both ends in

    unknown = student.get(url, params={"columns": "t,torque_of_the_moon"})
    assert unknown.status_code == 422 and unknown.json()["error"]["field"] == "columns"
    assert "torque_of_the_moon" in unknown.json()["error"]["message"]
    internal = student.get(url, params={"columns": "afc.theta1"})  # the rig's, but the PID rig records it not
    assert internal.status_code == 422 and "afc.theta1: not recorded" in internal.json()["error"]["message"]
    no_segment = student.get(url, params={"segment": 7})
    assert no_segment.status_code == 404 and no_segment.json()["error"]["field"] == "segment"


def test_a_stream_asking_for_older_samples_than_memory_holds_is_told_the_gap(make_settings, start_live, tmp_path,
                                                                           wait_for, collect_frames):
    live = start_live(make_settings(tmp_path, history_s=0.5))  # 500 samples at 1 kHz
    name = live.add_user("s")
    with live.client() as c:
        c.headers.update(live.bearer(name))
        sid = c.post("/sessions", json={"rig": "fractional", "run": True}).json()["id"]
        wait_for(lambda: c.get(f"/sessions/{sid}").json()["samples"] >= 2000)
        frames = asyncio.run(collect_frames(live.stream_url(sid, live.token(name), "columns=t&from=0"),
                                            until_samples=10))
        first = next(f for f in frames if f["type"] == "samples")
        assert first["start"] >= 1500 and first["gap"] == first["start"]
        c.delete(f"/sessions/{sid}")


def test_record_on_off_and_its_stretches_survive_a_restart(make_settings, start_live, tmp_path, wait_for):
    settings = make_settings(tmp_path)
    live = start_live(settings)
    name = live.add_user("s")
    with live.client() as c:
        c.headers.update(live.bearer(name))
        sid = c.post("/sessions", json={"rig": "fractional", "run": True, "recording": True}).json()["id"]
        get = lambda: c.get(f"/sessions/{sid}").json()  # noqa: E731
        wait_for(lambda: get()["recorded_samples"] >= 200)
        off_at = c.patch(f"/sessions/{sid}", json={"recording": False}).json()["samples"]
        wait_for(lambda: get()["samples"] >= off_at + 300)
        on_at = c.patch(f"/sessions/{sid}", json={"recording": True}).json()["samples"]
        wait_for(lambda: get()["samples"] >= on_at + 200)
        c.patch(f"/sessions/{sid}", json={"action": "stop"})
        before = get()
        csv_before = c.get(f"/sessions/{sid}/recording.csv").text
    live.shut_down()

    again = start_live(settings)
    with again.client() as c:
        c.headers.update(again.bearer(name))
        after = c.get(f"/sessions/{sid}").json()
        assert (after["recording"], after["recorded_samples"]) == (True, before["recorded_samples"])
        assert after["samples"] >= before["samples"]  # the index never goes back
        _, _, rows = _read(c.get(f"/sessions/{sid}/recording.csv").text)
        assert [r[:3] for r in rows] == [r[:3] for r in _read(csv_before)[2]]
        index = [int(r[0]) for r in rows]
        gaps = [(a, b) for a, b in zip(index, index[1:]) if b != a + 1]
        # One hole: the samples made while Record was off, between the two PATCHes (a tick either side).
        assert len(gaps) == 1 and off_at - 100 <= gaps[0][0] + 1 <= off_at + 100 and gaps[0][1] >= on_at - 100
