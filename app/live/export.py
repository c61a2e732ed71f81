"""What a downloaded recording says about itself: the CSV's ``#`` preamble."""

from __future__ import annotations

import json
from typing import Any

from .session import LiveSession


def rig_parameters(session: LiveSession) -> dict[str, Any]:
    """The rig's settings (``rig.*``) now, by the paths the API and lab sheets use, each with its unit."""
    return {s.path: {"value": session.setup[s.path], "unit": s.unit}
            for s in session.kind.settings.under("rig")}


def csv_preamble(session: LiveSession, stop: int, rig: dict[str, Any]) -> list[str]:
    header = session.recording.header()
    compact = {"separators": (",", ":")}
    lines = [f"DynoLab recording of session {session.id}" + (f" ({session.name})" if session.name else ""),
             f"rig: {session.rig}",
             f"owner: {session.owner_name}" + (f", course {session.course_name}" if session.course_name else ""),
             f"created: {header.get('created_at', session.created_at.isoformat())}",
             f"samples: {stop} (index 0..{stop - 1}); noise seed {session.seed}",
             "units: SI; each column's unit is in brackets; 'index' is the sample number, 't' the rig's time "
             "(it restarts at 0 on a reset)",
             f"rig settings: {json.dumps(rig, **compact)}"]
    for event in session.recording.events():
        if event.get("index", 0) > stop:
            break
        detail = ""
        if "setup" in event:
            detail = " " + json.dumps(event["setup"], **compact)
        elif event.get("message"):
            detail = " — " + event["message"]
        lines.append(f"at sample {event.get('index', 0)} ({event.get('wall', '')}): {event.get('event', '?')}{detail}")
    return lines
