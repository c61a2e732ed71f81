"""A recording-window answer, read from the server's own recording of the student's lab session.

The student names samples (``session_id``, ``from_index``, ``to_index``);
the samples and the setup in force over them come from the recording file
and its event log, never from the request, and are stored in the
submission so any worker, on any machine, grades exactly them.
"""

from __future__ import annotations

from typing import Any

import labs
from sim.settings import flatten

from ..errors import InvalidInput
from ..live.export import segments
from ..live.session import LiveSession
from ..models import User


def _refuse(field: str, message: str) -> InvalidInput:
    return InvalidInput(f"{field}: {message}", field=field, code="submission_format")


def _index(answer: dict[str, Any], key: str) -> int:
    value = answer.get(key)
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise _refuse(key, f"must be a sample index (a whole number ≥ 0), got {value!r}")
    return value


def window_recording(session: LiveSession, lab_id: str, answer: dict[str, Any],
                     user: User) -> tuple[labs.Recording, dict[str, Any]]:
    """(the window's samples and setup, the answer the grader reads); 422 if the window is not gradable."""
    extra = set(answer) - {"session_id", "from_index", "to_index"}
    if extra:
        raise _refuse(sorted(extra)[0], "not part of a recording-window answer (session_id, from_index, to_index)")
    if session.owner_id != user.id:
        raise _refuse("session_id", "submit a window of one of your own sessions")
    if session.lab is None or session.lab.lab_id != lab_id:
        raise _refuse("session_id", f"not a session of lab {lab_id}: open one with POST /sessions "
                                    f"{{\"rig\": …, \"lab\": \"{lab_id}\"}} and record there")
    physical = sorted(p for p in session.hidden if p.startswith("rig."))
    if session.hardware is not None and physical:
        # A board's physics is its own: the variant the grader knows (its truth) is not what it measured.
        raise _refuse("session_id", f"this session ran on a hardware rig, whose {', '.join(physical)} are the "
                                    f"rig's own, not your variant's; record this task's window on the simulator")
    start, stop = _index(answer, "from_index"), _index(answer, "to_index")
    recorded = session.samples
    if not start < stop <= recorded:
        raise _refuse("to_index", f"the window must satisfy from_index < to_index ≤ {recorded} (samples recorded)")
    segment = next(seg for seg in segments(session, recorded) if seg.start <= start < seg.stop or seg.stop == start)
    if stop > segment.stop:
        raise _refuse("to_index", f"the window crosses {segment.stop} where the recording restarts (t from 0) or "
                                  f"changes units; take it within samples {segment.start}–{segment.stop}")
    setup: dict[str, Any] | None = None
    for event in session.recording.events():
        index = int(event.get("index", 0))
        if event.get("event") != "setup":
            continue
        if index <= start:
            setup = event.get("setup")
        elif index < stop:
            raise _refuse("to_index", f"the setup changed at sample {index}, inside the window")
    if setup is None:
        raise _refuse("session_id", "the recording has no setup before the window")
    if not session.recording.covers(start, stop):
        held = ", ".join(f"{p.index}–{p.index + p.count}" for p in session.recording.stretches) or "none"
        raise _refuse("from_index", f"samples {start}–{stop} were not all recorded (Record was off for some of "
                                    f"them; recorded: {held}): record the window, then submit it")
    rows = session.recording.read(start, stop)
    columns = tuple(session.recording.columns)
    recording = labs.Recording(samples=rows.copy(), columns=columns, setup=flatten(setup))
    t = rows[:, columns.index("t")]
    graded = {"session_id": session.id, "from_index": start, "to_index": stop,
              "window": {"start_s": float(t[0]), "end_s": float(t[-1])}}
    return recording, graded
