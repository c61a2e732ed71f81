"""How much the caller's recordings take on disk, and their quota."""

from __future__ import annotations

from fastapi import APIRouter

from ..deps import CurrentUser, Live
from ..schemas import StoragePublic

router = APIRouter(prefix="/storage", tags=["storage"])


@router.get("", response_model=StoragePublic)
async def read_storage(user: CurrentUser, live: Live) -> StoragePublic:
    """Bytes your recordings keep, your quota (null: none) and whether the server's disk lets rigs start."""
    return StoragePublic(**live.storage(user))
