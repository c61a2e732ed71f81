"""What a downloaded recording says about itself: the CSV's ``#`` preamble."""

from __future__ import annotations

import dataclasses
import json
import re
from typing import Any

from .session import LiveSession


def rig_parameters(session: LiveSession) -> dict[str, Any]:
    """The rig's physical constants (SI, units in the names), as sim has them for this setup."""
    config = session.config if session.config is not None else session.engine.build(session.setup)
    return dataclasses.asdict(config.rig)


# What a spreadsheet reads as a formula at the start of a cell.
_FORMULA_START = ("=", "+", "-", "@", "\t", "\r")
_CONTROL = re.compile(r"[\x00-\x1f\x7f\u2028\u2029]")


def spreadsheet_safe(line: str) -> str:
    """One preamble line that no spreadsheet splits into a formula: control characters become
    spaces, and a cell (between commas) that would start a formula gets a leading ``'``."""
    cells = _CONTROL.sub(" ", line).split(",")
    return ",".join(c if i == 0 or not c.startswith(_FORMULA_START) else "'" + c for i, c in enumerate(cells))


def csv_preamble(session: LiveSession, stop: int, rig: dict[str, Any]) -> list[str]:
    header = session.recording.header()
    # ", " keeps every cell a spreadsheet makes of the JSON starting with a space, never a "-".
    compact = {"separators": (", ", ":")}
    lines = [f"DynoLab recording of session {session.id}" + (f" ({session.name})" if session.name else ""),
             f"rig: {session.rig}",
             f"owner: {session.owner_name}" + (f", course {session.course_name}" if session.course_name else ""),
             f"created: {header.get('created_at', session.created_at.isoformat())}",
             f"samples: {stop} (index 0..{stop - 1}); noise seed {session.seed}",
             "units: SI; each column's unit is in brackets; 'index' is the sample number, 't' the rig's time "
             "(it restarts at 0 on a reset)",
             f"rig parameters: {json.dumps(rig, **compact)}"]
    for event in session.recording.events():
        if event.get("index", 0) > stop:
            break
        detail = ""
        if "setup" in event:
            detail = " " + json.dumps(event["setup"], **compact)
        elif event.get("message"):
            detail = " — " + event["message"]
        lines.append(f"at sample {event.get('index', 0)} ({event.get('wall', '')}): {event.get('event', '?')}{detail}")
    return [spreadsheet_safe(line) for line in lines]
