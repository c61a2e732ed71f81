"""Live sessions: create, list, read, change, delete, stream, download."""

from __future__ import annotations

import asyncio
import math
from typing import Annotated

from fastapi import APIRouter, Query, Request, WebSocket
from fastapi.responses import StreamingResponse

from ..deps import CurrentUser, Live, SettingsDep, WebSocketLogin, owned_session
from ..errors import InvalidInput
from ..grading.benches import lab_bench
from ..hardware_rigs.service import HARDWARE_KINDS
from ..hardware_rigs.service import bind as bind_hardware
from ..live.export import CsvQuery, recording_csv
from ..live.stream import Stream, parse_columns
from ..schemas import SessionCreate, SessionPublic, SessionsPublic, SessionUpdate

router = APIRouter(prefix="/sessions", tags=["sessions"])


@router.post("", response_model=SessionPublic, status_code=201)
async def create_session(body: SessionCreate, user: CurrentUser, live: Live, request: Request) -> SessionPublic:
    """Create a session (stopped unless ``run`` is true) on the simulator, or on a hardware rig in your booked
    slot (``hardware``); ``lab``: on your variant of that lab."""
    key = request.app.state.settings.variants_key
    bench = await asyncio.to_thread(lab_bench, request.app.state.db, body.lab, body.rig, user, key) \
        if body.lab else None
    board = None
    if body.hardware is not None:
        board = await asyncio.to_thread(bind_hardware, request.app.state.db, body.hardware, user,
                                        request.app.state.settings.rig_allowed_addresses)
        if body.rig not in HARDWARE_KINDS:
            raise InvalidInput(f"rig: a hardware rig is a {', '.join(HARDWARE_KINDS)} rig", field="rig")
    session = await live.create(user, body.rig, body.name, body.setup or {}, body.run, bench, board, body.recording)
    return SessionPublic.of(session, user)


@router.get("", response_model=SessionsPublic)
async def list_sessions(user: CurrentUser, live: Live) -> SessionsPublic:
    """Your sessions; for an instructor, also every session of the course."""
    sessions = [SessionPublic.of(s, user) for s in live.visible_to(user)]
    return SessionsPublic(data=sessions, count=len(sessions))


@router.get("/{session_id}", response_model=SessionPublic)
async def read_session(session_id: str, user: CurrentUser, live: Live) -> SessionPublic:
    """One session, its setup and how much it has recorded."""
    session = owned_session(live, session_id, user)
    if session.owner_id == user.id:
        session.touch()
    return SessionPublic.of(session, user)


@router.patch("/{session_id}", response_model=SessionPublic)
async def update_session(session_id: str, body: SessionUpdate, user: CurrentUser, live: Live) -> SessionPublic:
    """Change the name, the setup (the settings sent, merged) or whether it records, then run, stop or reset."""
    session = owned_session(live, session_id, user, write=True)
    await live.update(session, user, body.setup, body.name, body.action, body.recording)
    return SessionPublic.of(session, user)


@router.delete("/{session_id}", status_code=204)
async def delete_session(session_id: str, user: CurrentUser, live: Live) -> None:
    """Stop the session and delete it with its recording."""
    session = owned_session(live, session_id, user, write=True)
    await live.delete(session)


@router.get("/{session_id}/latest")
async def latest_sample(session_id: str, user: CurrentUser, live: Live) -> dict:
    """The newest sample by column name (``null`` before the first)."""
    session = owned_session(live, session_id, user)
    sample = session.latest()
    if sample is not None:
        sample.pop("index", None)  # said once, as the integer beside it
        # A hardware rig's columns it cannot measure are NaN: null in JSON.
        shown: dict[str, float | None] = {k: (v if math.isfinite(v) else None) for k, v in sample.items()}
        return {"index": session.samples - 1, "sample": shown}
    return {"index": session.samples - 1, "sample": sample}


@router.get("/{session_id}/recording.csv", response_class=StreamingResponse,
            responses={200: {"content": {"text/csv": {}}, "description": "The recording with a # header."}})
async def download_recording(
        session_id: str, user: CurrentUser, live: Live,
        segment: Annotated[int | None, Query(ge=0, description="Only this segment (numbered in the preamble).")] = None,
        from_s: Annotated[float | None, Query(allow_inf_nan=False, description="Only rows with t ≥ this (s).")] = None,
        to_s: Annotated[float | None, Query(allow_inf_nan=False, description="Only rows with t ≤ this (s).")] = None,
        columns: Annotated[str | None, Query(max_length=1000, description="Comma-separated recorded columns "
                                                                          "(default: all it records).")] = None,
) -> StreamingResponse:
    """The recording as CSV: a ``#`` header (rig, units, controller, parameters, events), then the samples
    (``index``, ``segment``, the columns; ``t`` rounded to the sample period), of a segment or a span of t."""
    session = owned_session(live, session_id, user)
    wanted = tuple(c.strip() for c in columns.split(",") if c.strip()) if columns else None
    query = CsvQuery(segment=segment, from_s=from_s, to_s=to_s, columns=wanted)
    lines = await asyncio.to_thread(recording_csv, session, user.role == "student", query)
    headers = {"Content-Disposition": f'attachment; filename="dynolab-{session.id}.csv"'}
    return StreamingResponse(lines, media_type="text/csv", headers=headers)


@router.websocket("/{session_id}/stream")
async def stream_session(websocket: WebSocket, session_id: str, login: WebSocketLogin, live: Live,
                         settings: SettingsDep,
                         start: Annotated[int | None, Query(alias="from", ge=0)] = None,
                         columns: Annotated[str | None, Query(max_length=1000)] = None) -> None:
    """Every new sample, columnar, from ``?from=<index>`` (default: from now on)."""
    session = owned_session(live, session_id, login.user)
    wanted = parse_columns(session, columns)
    with live.sockets.hold(login.user.id, session.id):
        await websocket.accept()
        with websocket.app.state.sockets.track(login.token_hash, websocket):  # logging out closes it (4401)
            await Stream(websocket, session, start, wanted, settings.stream_max_lag_s,
                         settings.stream_frame_max_samples, settings.stream_resume_max_s).run()

