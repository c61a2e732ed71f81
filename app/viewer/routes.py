"""Routes of the 3D view: the page and its WebSocket, behind the owner check.

``GET /sessions/{id}/view/`` is viser's client page; it opens its socket at
``/sessions/{id}/view``, which is relayed to the session's own viser server
on localhost (started by the first viewer). Both check the login and that
the session is the caller's, exactly as the sessions API does.
"""

from __future__ import annotations

import asyncio
import contextlib
import html
import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import APIRouter, FastAPI, Request, WebSocket
from fastapi.responses import RedirectResponse, Response
from starlette.websockets import WebSocketDisconnect

from ..deps import CurrentUser, owned_session, websocket_login
from ..errors import InvalidInput, TooManyStreams
from .hub import HOST_GONE_REASON, ViewerHub, view_title
from .link import HostGone
from .options import is_gone, scene_options
from .proxy import PAGE_HEADERS, SUBPROTOCOL, client_html, pipe, wants_viser

log = logging.getLogger(__name__)


def viewer_hub(app: FastAPI) -> ViewerHub:
    """The app's hub of view servers (made on first use if the lifespan did not run)."""
    hub = getattr(app.state, "viewers", None)
    if hub is None:
        hub = app.state.viewers = ViewerHub(options_for=scene_options, is_gone=is_gone)
    return hub


@asynccontextmanager
async def lifespan(app: FastAPI) -> AsyncIterator[None]:
    hub = viewer_hub(app)
    try:
        yield
    finally:
        await asyncio.to_thread(hub.close)


router = APIRouter(tags=["view"], lifespan=lifespan)


@router.get("/sessions/{session_id}/view/", response_class=Response,
            responses={200: {"content": {"text/html": {}}, "description": "viser's client page"}})
def view_page(session_id: str, request: Request, user: CurrentUser) -> Response:
    """The live 3D view of one of your sessions (viser's client page)."""
    session = owned_session(request.app.state.live, session_id, user)
    # The tab says which session it shows (viser's page says "Viser").
    title = b"<title>" + html.escape(view_title(session)).encode() + b"</title>"
    page = client_html().replace(b"<title>Viser</title>", title, 1)
    return Response(page, media_type="text/html; charset=utf-8", headers=PAGE_HEADERS)


@router.get("/sessions/{session_id}/view", include_in_schema=False)
def view_page_slash(session_id: str) -> RedirectResponse:
    return RedirectResponse(f"/sessions/{session_id}/view/", status_code=307)


@router.websocket("/sessions/{session_id}/view")
async def view_socket(websocket: WebSocket, session_id: str) -> None:
    """The view's socket, relayed to the session's viser server after the same checks as the page."""
    login = await websocket_login(websocket)
    session = owned_session(websocket.app.state.live, session_id, login.user)
    if not wants_viser(websocket):
        raise InvalidInput(f"the 3D view speaks the WebSocket subprotocol {SUBPROTOCOL} only "
                           "(reload the page if the server was upgraded)", field="subprotocol")
    try:
        with websocket.app.state.live.sockets.hold(login.user.id, session.id):
            await _relay(websocket, session, session_id, login.token_hash)
    except TooManyStreams as exc:
        # Accepted with the subprotocol the browser offered, or it reports a failed handshake, not the reason.
        await websocket.accept(subprotocol=SUBPROTOCOL)
        await websocket.close(exc.ws_close_code, exc.message)


async def _relay(websocket: WebSocket, session, session_id: str, token_hash: str) -> None:
    hub = viewer_hub(websocket.app)
    try:
        viewer = await hub.acquire(session)
    except (HostGone, RuntimeError, TimeoutError) as exc:  # the host could not start or open it
        log.warning("no view server for session %s: %s", session_id, _reason(exc))
        with contextlib.suppress(*_BROWSER_GONE):
            await websocket.accept(subprotocol=SUBPROTOCOL)
            await websocket.close(1011, HOST_GONE_REASON)
        return

    async def closing(upstream_ended: bool) -> tuple[int, str] | None:
        # The server's socket closes as its process dies, a moment before the
        # process is seen gone: give a vanished upstream that moment.
        if upstream_ended and viewer.host_alive:
            await asyncio.to_thread(viewer.link.wait_exit, 0.5)
        return None if viewer.host_alive else (1011, HOST_GONE_REASON)

    try:
        try:
            await websocket.accept(subprotocol=SUBPROTOCOL)
        except _BROWSER_GONE:
            # Starting the viewer host takes a moment (the first view after a server start):
            # a browser closed or reloaded meanwhile has nobody left to answer.
            log.info("the browser of session %s's 3D view left before its server was ready", session_id)
            return
        with websocket.app.state.sockets.track(token_hash, websocket):  # logging out closes it (4401)
            await pipe(websocket, viewer.port, closing=closing, secret=viewer.secret)
    except OSError as exc:  # the viser server went away under us (stopped, deleted, host died)
        log.warning("view relay for session %s lost its server: %s", session_id, _reason(exc))
        with contextlib.suppress(*_BROWSER_GONE):
            await websocket.close(*(await closing(True) or (1011, "the 3D view's server stopped")))
    finally:
        hub.release(viewer)


# What sending to a browser that has gone raises: uvicorn's ClientDisconnected (an OSError),
# or Starlette's WebSocketDisconnect / RuntimeError once the socket is known to be closed.
_BROWSER_GONE = (OSError, WebSocketDisconnect, RuntimeError)


def _reason(exc: BaseException) -> str:
    """A log line's reason even when the exception has no message (TimeoutError(), ClientDisconnected())."""
    text = str(exc)
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
