"""A recording's CSV says each segment's own units and where ``t`` restarts.

The loop is switched by its setting's path, ``controller.loop``.
"""

from __future__ import annotations

import csv
import io

import pytest


@pytest.fixture
def student(sqlite_server):
    _, c = sqlite_server.user_client()
    yield c
    for s in c.get("/sessions").json()["data"]:
        c.delete(f"/sessions/{s['id']}")
    c.close()


def _read(text):
    comments = [ln[2:] for ln in text.splitlines() if ln.startswith("# ")]
    rows = list(csv.reader(io.StringIO("\n".join(ln for ln in text.splitlines() if not ln.startswith("#")))))
    return comments, rows[0], rows[1:]


def test_each_segment_says_its_units_and_a_reset_starts_one(student, wait_for):
    sid = student.post("/sessions", json={"rig": "fractional", "run": True, "recording": True}).json()["id"]
    get = lambda: student.get(f"/sessions/{sid}").json()  # noqa: E731
    wait_for(lambda: get()["samples"] >= 200)
    first = get()
    position = {"setup": {"controller": {"loop": "position"}}}
    after = student.patch(f"/sessions/{sid}", json=position).json()["units"]["reference"]
    assert (first["units"]["reference"], after) == ("rad/s", "rad")
    switched = get()["samples"]
    wait_for(lambda: get()["samples"] >= switched + 200)
    before_reset = get()["samples"]
    reset_at = student.patch(f"/sessions/{sid}", json={"action": "reset"}).json()["samples"]
    wait_for(lambda: get()["samples"] >= reset_at + 200)
    student.patch(f"/sessions/{sid}", json={"action": "stop"})

    comments, header, rows = _read(student.get(f"/sessions/{sid}/recording.csv").text)
    assert header[:3] == ["index", "segment", "t [s]"]
    assert "reference [per segment]" in header and "velocity [rad/s]" in header
    seg = [int(r[1]) for r in rows]
    t = [float(r[2]) for r in rows]
    starts = [i for i in range(len(seg)) if i == 0 or seg[i] != seg[i - 1]]
    assert [seg[i] for i in starts] == [0, 1, 2]
    # Segment 1 begins where the loop changed, between the samples counted before the PATCH and after it
    # (on a loaded machine one tick may run many periods: no fixed count of samples is "soon"); segment 2
    # at the reset.
    assert first["samples"] <= starts[1] <= switched
    assert before_reset <= starts[2] <= reset_at
    assert t[starts[2]] < t[starts[2] - 1] and t[starts[2]] < 0.05
    # Inside a segment t only grows: a student's script never meets a restart mid-segment.
    assert all(t[i] > t[i - 1] for i in range(1, len(t)) if seg[i] == seg[i - 1])
    lines = {c.split(":")[0]: c for c in comments if c.startswith("segment ")}
    assert "reference [rad/s]" in lines["segment 0"] and "from the start" in lines["segment 0"]
    assert "reference [rad]" in lines["segment 1"] and "reference rad/s → rad" in lines["segment 1"]
    assert "reference [rad]" in lines["segment 2"] and "reset" in lines["segment 2"]
    assert f"samples {starts[2]}..{len(rows) - 1}" in lines["segment 2"]


def test_one_setup_one_segment_with_units_in_the_header(student, wait_for):
    sid = student.post("/sessions", json={"rig": "fractional", "run": True, "recording": True}).json()["id"]
    wait_for(lambda: student.get(f"/sessions/{sid}").json()["samples"] >= 100)
    student.patch(f"/sessions/{sid}", json={"action": "stop"})
    comments, header, rows = _read(student.get(f"/sessions/{sid}/recording.csv").text)
    assert "reference [rad/s]" in header and {r[1] for r in rows} == {"0"}
    assert [c for c in comments if c.startswith("segment ")] == [
        f"segment 0: samples 0..{len(rows) - 1},from the start,units as in the header row"]


def test_latest_gives_the_index_once_as_an_integer(student, wait_for):
    sid = student.post("/sessions", json={"rig": "fractional", "run": True, "recording": True}).json()["id"]
    wait_for(lambda: student.get(f"/sessions/{sid}").json()["samples"] >= 10)
    latest = student.get(f"/sessions/{sid}/latest").json()
    student.patch(f"/sessions/{sid}", json={"action": "stop"})
    assert isinstance(latest["index"], int) and "index" not in latest["sample"]
