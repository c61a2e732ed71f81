"""The server's own state, for instructors: how the scheduler keeps up."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from ..deps import Instructor, Live

router = APIRouter(prefix="/server", tags=["server"])


@router.get("/stats")
async def server_stats(user: Instructor, live: Live) -> dict[str, Any]:
    """Sessions, running rigs, streams, ticks, late ticks, stepping time (ms) and real time given up (s)."""
    return live.stats()
