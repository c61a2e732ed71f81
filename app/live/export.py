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

from ..errors import InvalidInput, NotFound
from ..spreadsheet import preamble_line
from .recording import CsvView, csv_lines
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


@dataclass(frozen=True)
class CsvQuery:
    """What a download asks for: a segment (its number) and/or a span of ``t`` (s), and columns (None: all
    recorded)."""

    segment: int | None = None
    from_s: float | None = None
    to_s: float | None = None
    columns: tuple[str, ...] | None = None


def csv_columns(session: LiveSession, wanted: tuple[str, ...] | None) -> tuple[str, ...]:
    """The recorded columns asked for, in the order asked; a 422 naming the first the recording lacks."""
    recorded = session.recording.columns
    if not wanted:
        return recorded
    for c in wanted:
        if c not in recorded:
            why = (f"not recorded in this session (it records {', '.join(recorded)})" if c in session.columns
                   else f"unknown column; this recording has {', '.join(recorded)}")
            raise InvalidInput(f"columns: {c}: {why}", field="columns")
    return tuple(dict.fromkeys(wanted))


def t_decimals(session: LiveSession) -> int:
    """Digits after the point that every sample period the recording ran at needs (1 ms: 3)."""
    periods = {session.sample_period_s}
    for event in session.recording.events():
        setup = event.get("setup")
        if isinstance(setup, dict) and isinstance(setup.get("rig"), dict):
            dt = setup["rig"].get("sample_period_s")
            if isinstance(dt, int | float) and dt > 0:
                periods.add(float(dt))
    return max(_digits(dt) for dt in periods)


def _digits(dt: float) -> int:
    for d in range(16):
        if abs(round(dt, d) - dt) <= 1e-9 * dt:
            return d
    return 15


def recording_csv(session: LiveSession, for_student: bool = False, query: CsvQuery = CsvQuery()) -> Iterator[bytes]:
    """The recording so far (or the part ``query`` asks for) as CSV: the ``#`` preamble, a header row with
    each column's unit, the samples; ``t`` rounded to the sample period.

    Reads the event log, so call it on a worker thread; the rows are read as the lines are taken. A 422
    for a segment it does not have or a column it does not record.
    """
    stop = session.samples
    segs = segments(session, stop)
    start, end = 0, stop
    if query.segment is not None:
        if not 0 <= query.segment < len(segs):
            # A segment the recording does not have is a resource that is not there (the request's form is fine).
            raise NotFound(f"segment: this recording has segments 0..{len(segs) - 1}, not {query.segment}",
                               field="segment")
        start, end = segs[query.segment].start, segs[query.segment].stop
    if query.from_s is not None and query.to_s is not None and query.to_s < query.from_s:
        raise InvalidInput(f"to_s: must be at least from_s ({query.from_s:g} s), got {query.to_s:g} s",
                           field="to_s")
    view = CsvView(start, end, csv_columns(session, query.columns), t_decimals(session), query.from_s, query.to_s)
    preamble = csv_preamble(session, stop, segs, for_student, view)
    return csv_lines(session.recording, preamble, header_units(segs, view.columns), view,
                     [seg.start for seg in segs])


def csv_preamble(session: LiveSession, stop: int, segs: list[Segment], for_student: bool = False,
                 view: CsvView | None = None) -> list[str]:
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
             preamble_line(f"samples: {session.recording.count} recorded of {stop} run (index 0..{stop - 1}; the "
                           f"rig records only while Record is on); noise seed {session.seed}"),
             preamble_line("this file", _view_line(view, segs)),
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


def _view_line(view: CsvView | None, segs: list[Segment]) -> str:
    if view is None:
        return "every recorded sample"
    parts = [f"indices {view.start}..{view.stop - 1}" if (view.start, view.stop) != (0, segs[-1].stop)
             else "every recorded sample"]
    if view.t_from_s is not None or view.t_to_s is not None:
        lo = "" if view.t_from_s is None else f"{view.t_from_s:g} s ≤ "
        hi = "" if view.t_to_s is None else f" ≤ {view.t_to_s:g} s"
        parts.append(f"where {lo}t{hi}")
    if view.t_decimals is not None:
        parts.append(f"t rounded to {view.t_decimals} decimals (the sample period's)")
    return "; ".join(parts) + f"; columns {', '.join(view.columns)}"
