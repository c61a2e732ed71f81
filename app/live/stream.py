"""The WebSocket stream of a session's samples.

Frames are JSON text. A samples frame carries every sample since the
client's last one, columnar::

    {"type": "samples", "start": 1200, "columns": ["t", ...], "data": {"t": [...], ...},
     "gap": 0, "due_s": 1767.25}

``start`` is the index of the first sample; ``gap`` the number of samples
skipped since the previous frame (0 unless the client fell behind, or asked
for samples older than the history holds);
``due_s`` the wall-clock (Unix) time the frame's last sample was due in
real time. Status frames (``{"type": "status", "status", "message", ...}``)
come first and whenever the status or setup changes.

The stream keeps nothing but a cursor into the session's history (its
newest samples in memory, recorded to disk or not). ``send`` waits
while the socket's buffer is full, so a slow client holds up only itself;
once it is more than ``stream_max_lag_s`` behind a running rig, it skips to
the newest chunk and the frame says how much it skipped. A client that
connects with an old ``from`` (a reconnect) first gets its backlog, up to
``stream_resume_max_s`` of it, on top of that allowance.
"""

from __future__ import annotations

import asyncio
import contextlib
from typing import Any

import numpy as np
import orjson
from starlette.websockets import WebSocket, WebSocketDisconnect

from ..errors import InvalidInput
from .session import LiveSession

# A WebSocket close reason is at most 123 bytes: name what is wrong, and where the full list is.
_REASON_BYTES = 123


def parse_columns(session: LiveSession, columns: str | None) -> list[str]:
    if not columns:
        return list(session.columns)
    wanted = [c.strip() for c in columns.split(",") if c.strip()]
    unknown = [c for c in wanted if c not in session.columns]
    if unknown:
        raise InvalidInput(unknown_columns_reason(unknown), field="columns")
    return wanted


def unknown_columns_reason(unknown: list[str]) -> str:
    """"unknown column(s) a, b; GET /api/v1/rigs lists this rig's" — cut to fit a close frame."""
    tail = "; GET /api/v1/rigs lists this rig's"
    shown: list[str] = []
    for name in unknown:
        more = f" (+{len(unknown) - len(shown) - 1} more)" if len(shown) + 1 < len(unknown) else ""
        text = f"unknown column(s) {', '.join([*shown, name[:40]])}{more}{tail}"
        if len(text.encode()) > _REASON_BYTES:
            break
        shown.append(name[:40])
    rest = f" (+{len(unknown) - len(shown)} more)" if len(shown) < len(unknown) else ""
    return f"unknown column(s) {', '.join(shown) or '…'}{rest}{tail}"


class Stream:
    """One client's view of one session."""

    def __init__(self, websocket: WebSocket, session: LiveSession, start: int | None, columns: list[str],
                 max_lag_s: float, frame_max_samples: int, resume_max_s: float = 0.0):
        self.ws = websocket
        self.session = session
        self.cursor = session.samples if start is None else max(0, min(start, session.samples))
        self.columns = columns
        self.idx = np.array([session.columns.index(c) for c in columns], dtype=np.intp)
        self.max_lag_s = max_lag_s
        # Until it first catches up, a resuming client may be as far behind as it started (capped).
        self.allowance_s = min(resume_max_s, (session.samples - self.cursor) * session.sample_period_s)
        self.frame_max = frame_max_samples
        self.frames = 0
        self.skipped = 0

    async def run(self) -> None:
        reader = asyncio.create_task(self._drain_incoming())
        writer = asyncio.create_task(self._send_loop())
        try:
            done, _ = await asyncio.wait({reader, writer}, return_when=asyncio.FIRST_COMPLETED)
            for task in done:
                if not task.cancelled() and task.exception() is not None and task is writer:
                    exc = task.exception()
                    if exc is not None and not isinstance(exc, (WebSocketDisconnect, OSError, RuntimeError)):
                        raise exc
        finally:
            for task in (reader, writer):
                task.cancel()
                with contextlib.suppress(BaseException):
                    await task

    async def _drain_incoming(self) -> None:
        """The client sends nothing we need; reading is how we learn it has gone."""
        while True:
            message = await self.ws.receive()
            if message["type"] == "websocket.disconnect":
                return

    def _status(self) -> dict[str, Any]:
        """The session's status frame, with the columns (and units) this stream sends, not all the rig's."""
        frame = self.session.status_frame()
        frame["columns"] = list(self.columns)
        frame["units"] = {c: u for c, u in frame["units"].items() if c in self.columns}
        return frame

    async def _send(self, frame: dict[str, Any]) -> None:
        await self.ws.send_text(orjson.dumps(frame, option=orjson.OPT_SERIALIZE_NUMPY).decode())

    async def _send_loop(self) -> None:
        s = self.session
        version = s.version
        with s.subscribed():
            await self._send(self._status())
            while True:
                waiter = s.waiter()
                if s.deleted:
                    await self._send(self._status())
                    await self.ws.close(code=1000, reason="session deleted")
                    return
                if s.version != version:
                    version = s.version
                    # Samples recorded before the change go out before its status frame.
                    until = s.samples
                    while self.cursor < until and not s.deleted:
                        await self._send_samples(until)
                    if not s.deleted:
                        await self._send(self._status())
                    continue
                if self.cursor < s.samples:
                    await self._send_samples()
                    continue
                await waiter.wait()

    async def _send_samples(self, until: int | None = None) -> None:
        s = self.session
        end = s.samples if until is None else until
        gap = 0
        if s.status == "running" and (end - self.cursor) * s.sample_period_s > self.max_lag_s + self.allowance_s:
            target = max(self.cursor, min(s.last_chunk_start, end - 1))
            gap, self.cursor = target - self.cursor, target
            self.skipped += gap
        oldest = s.history.start
        if self.cursor < oldest:  # older than the memory holds (a long reconnect): from its oldest, said as a gap
            gap += oldest - self.cursor
            self.skipped += oldest - self.cursor
            self.cursor = oldest
        stop = min(end, self.cursor + self.frame_max)
        rows = s.read(self.cursor, stop)
        if not len(rows):
            return
        data = np.ascontiguousarray(rows[:, self.idx].T)
        due = s.last_due_s - (s.samples - stop) * s.sample_period_s if s.last_due_s is not None else None
        frame = {"type": "samples", "start": self.cursor, "columns": self.columns,
                 "data": {c: data[j] for j, c in enumerate(self.columns)}, "gap": gap, "due_s": due}
        self.cursor += len(rows)
        if self.cursor >= end:
            self.allowance_s = 0.0
        self.frames += 1
        await self._send(frame)
