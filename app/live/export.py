"""What a downloaded recording says about itself: the CSV's ``#`` preamble and its segments.

A recording is cut into **segments**: a new one starts where ``t`` restarts
at 0 (a reset, or a run from rest after a fault or a server restart) and
where a setup change changes a column's unit (the reference is in rad for
the position loop, rad/s for the velocity loop). The CSV's ``segment``
column numbers them from 0; the preamble gives each one's samples, why it
began and, for the columns whose unit changes, its units. So an analysis
script can group by segment and never mix rad with rad/s, or two runs'
``t``.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from sim.errors import SettingError
from sim.settings import masked

from ..spreadsheet import preamble_line
from .recording import csv_lines
from .session import LiveSession


def rig_parameters(session: LiveSession, for_student: bool = False) -> dict[str, Any]:
    """The rig's settings (``rig.*``) now, by the paths the API and lab sheets use, each with its unit.

    For the student of a lab session, their own parameters are null: the sheet asks them to measure those.
    """
    shown = masked(session.setup, session.hidden) if for_student else session.setup
    return {s.path: {"value": shown[s.path], "unit": s.unit} for s in session.kind.settings.under("rig")}


@dataclass(frozen=True)
class Segment:
    start: int
    stop: int
    why: str
    units: dict[str, str]


def _units_of(session: LiveSession, setup: dict[str, Any] | None, fallback: dict[str, str]) -> dict[str, str]:
    if setup is None:
        return fallback
    try:
        return session.kind.column_units(session.kind.validate(setup))
    except SettingError:  # a setup stored by an older version of the server: keep what we had
        return fallback


def segments(session: LiveSession, stop: int) -> list[Segment]:
    """The recording's samples ``0..stop-1`` cut where ``t`` restarts or a unit changes."""
    cuts: list[tuple[int, str, dict[str, str]]] = []
    units = dict(session.units)
    first = True
    for event in session.recording.events():
        index = int(event.get("index", 0))
        if index > stop:
            break
        kind = event.get("event")
        if kind == "setup":
            new = _units_of(session, event.get("setup"), units)
            if first:
                cuts.append((index, "the start", new))
                first = False
            elif new != units:
                changed = ", ".join(f"{c} {units.get(c, '?')} → {u}" for c, u in new.items() if units.get(c) != u)
                cuts.append((index, f"a setup change ({changed})", new))
            units = new
        elif kind == "reset":
            cuts.append((index, "a reset (t restarts at 0)", units))
        elif kind == "run" and event.get("from_rest"):
            cuts.append((index, "a run from rest (t restarts at 0)", units))
    if not cuts or cuts[0][0] > 0:
        cuts.insert(0, (0, "the start", dict(session.units)))
    segs: list[Segment] = []
    for index, why, seg_units in cuts:
        index = min(index, stop)
        if segs and index <= segs[-1].start:  # two cuts at one sample make one segment
            last = segs[-1]
            segs[-1] = Segment(last.start, stop, last.why if last.start == 0 else why, seg_units)
            continue
        if segs:
            segs[-1] = dataclasses.replace(segs[-1], stop=index)
        segs.append(Segment(index, stop, why, seg_units))
    # An empty stretch (two resets in a row, or one just made) holds nothing to label.
    return [seg for seg in segs if seg.stop > seg.start] or segs[:1]


def header_units(segs: list[Segment], columns: tuple[str, ...]) -> dict[str, str]:
    """Each column's unit for the header row; ``per segment`` where the segments differ."""
    out = {}
    for c in columns:
        seen = {seg.units.get(c, "") for seg in segs}
        out[c] = seen.pop() if len(seen) == 1 else "per segment"
    return out


def recording_csv(session: LiveSession, for_student: bool = False) -> Iterator[bytes]:
    """The recording so far as CSV: the ``#`` preamble, a header row with each column's unit, the samples.

    Reads the event log, so call it on a worker thread; the rows are read as the lines are taken.
    """
    stop = session.samples
    segs = segments(session, stop)
    preamble = csv_preamble(session, stop, segs, for_student)
    return csv_lines(session.recording, preamble, header_units(segs, session.columns), stop,
                     [seg.start for seg in segs])


def csv_preamble(session: LiveSession, stop: int, segs: list[Segment], for_student: bool = False) -> list[str]:
    """The ``#`` lines, each a CSV row: our label first, then the values (names, JSON) as cells of their own."""
    rig = rig_parameters(session, for_student)
    header = session.recording.header()
    hardware = session.hardware
    lines = [preamble_line(f"DynoLab recording of session {session.id}",
                           *([f"({session.name})"] if session.name else [])),
             preamble_line(f"rig: {session.rig} on the hardware rig", hardware.rig_name,
                           "the board's samples; each run's loop jitter and missed deadlines logged below")
             if hardware else preamble_line(f"rig: {session.rig} (simulated)"),
             preamble_line("owner", session.owner_name, *([f"course {session.course_name}"]
                                                            if session.course_name else [])),
             preamble_line(f"created: {header.get('created_at', session.created_at.isoformat())}"),
             preamble_line(f"samples: {stop} (index 0..{stop - 1}); noise seed {session.seed}"),
             preamble_line("units: SI; each column's unit is in brackets; 'index' is the sample number; 't' the "
                           "rig's time (it restarts at 0 on a reset); 'segment' numbers the stretches with one t "
                           "and one set of units"),
             preamble_line("rig settings", json.dumps(rig))]
    for event in session.recording.events():
        if event.get("index", 0) > stop:
            break
        label = f"at sample {int(event.get('index', 0))} ({event.get('wall', '')}): {event.get('event', '?')}"
        if "setup" in event:
            shown = masked(event["setup"], session.hidden) if for_student else event["setup"]
            lines.append(preamble_line(label, json.dumps(shown)))
        else:
            lines.append(preamble_line(label, *([str(event["message"])] if event.get("message") else [])))
    varying = [c for c, u in header_units(segs, session.columns).items() if u == "per segment"]
    for k, seg in enumerate(segs):
        units = ("units " + "; ".join(f"{c} [{seg.units.get(c, '')}]" for c in varying)) if varying else \
            "units as in the header row"
        span = f"samples {seg.start}..{seg.stop - 1}" if seg.stop > seg.start else "no samples yet"
        lines.append(preamble_line(f"segment {k}: {span}", f"from {seg.why}", units))
    return lines
