"""Routes of the 3D view: the page and its WebSocket, behind the owner check."""

from fastapi import APIRouter

router = APIRouter(tags=["view"])
