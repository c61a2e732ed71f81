"""Stand-in 3D viewers for the load benchmarks: one viser socket per session,
through the app's relay at ``/sessions/{id}/view``, reading every frame.

``benchmarks/live_sessions.py --viewers`` loads :func:`open_viewers` from here.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator, Mapping, Sequence

from websockets.asyncio.client import connect

SUBPROTOCOL = "viser-v1.1.1"  # the app's viser (pinned in pyproject.toml)


class ViewerStats:
    """Bytes and frames received per session id, and any connection errors.

    (A plain class: live_sessions.py loads this file without registering it
    as a module, which dataclasses need.)
    """

    def __init__(self) -> None:
        self.bytes: dict[str, int] = {}
        self.frames: dict[str, int] = {}
        self.errors: list[str] = []


async def _watch(url: str, token: str, sid: str, stats: ViewerStats, stop: asyncio.Event) -> None:
    try:
        async with connect(url, subprotocols=[SUBPROTOCOL], additional_headers={"Authorization": f"Bearer {token}"},
                           max_size=None, compression=None) as ws:
            while not stop.is_set():
                try:
                    frame = await asyncio.wait_for(ws.recv(), timeout=0.5)
                except TimeoutError:
                    continue
                stats.bytes[sid] = stats.bytes.get(sid, 0) + len(frame)
                stats.frames[sid] = stats.frames.get(sid, 0) + 1
    except Exception as exc:  # a benchmark reports failures, it does not stop on them
        stats.errors.append(f"{sid}: {exc!r}")


@contextlib.asynccontextmanager
async def open_viewers(base_url: str, session_ids: Sequence[str],
                       tokens: Mapping[str, str]) -> AsyncIterator[ViewerStats]:
    """Keep one viewer per session connected for the body of the ``async with``."""
    ws_base = base_url.replace("http://", "ws://", 1).rstrip("/")
    stats = ViewerStats()
    stop = asyncio.Event()
    tasks = [asyncio.create_task(_watch(f"{ws_base}/sessions/{sid}/view", tokens[sid], sid, stats, stop))
             for sid in session_ids]
    try:
        yield stats
    finally:
        stop.set()
        await asyncio.gather(*tasks, return_exceptions=True)
