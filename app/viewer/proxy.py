"""The viser client page and the byte pipe between a browser and a local viser server.

The browser never reaches a viser port: the app serves the wheel's prebuilt
client page and relays its one WebSocket to ``ws://127.0.0.1:<port>/``.
The client derives its socket URL from the page URL (http→ws, query and a
trailing ``/`` dropped), so a page at ``/sessions/ID/view/`` connects to
``/sessions/ID/view``.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
from collections.abc import Awaitable, Callable
from pathlib import Path

import viser
import websockets
from starlette.websockets import WebSocket, WebSocketDisconnect
from websockets.typing import Subprotocol

from .host import RELAY_HEADER

# The client in the wheel sends exactly this; the server closes (1002) on any other.
SUBPROTOCOL = f"viser-v{viser.__version__}"
CLIENT_HTML = Path(viser.__file__).resolve().parent / "client" / "build" / "index.html"
MAX_MESSAGE_BYTES = 50 * 1024 * 1024  # viser's own limit
# connect-src 'self' keeps the page's ?websocket= parameter from pointing it elsewhere.
PAGE_HEADERS = {
    "Content-Security-Policy": "connect-src 'self' data: blob:; frame-ancestors 'self'",
    "Cache-Control": "private, max-age=300",
    "X-Content-Type-Options": "nosniff",
}


# Inside the bench's iframe the view is small and the bench shows the controls and
# the status, so viser's control panel (a floating window, or a bottom sheet below
# 576 px) and its notifications are hidden there; opened in a tab of its own, the
# page is viser's unchanged.
EMBED_SNIPPET = b"""<style id="dynolab-embed">
html.dynolab-embedded [data-floating-window],
html.dynolab-embedded .mantine-Paper-root[style*="position: fixed"],
html.dynolab-embedded .mantine-Notifications-root { display: none !important; }
</style>
<script>if (window.top !== window.self) document.documentElement.classList.add("dynolab-embedded");</script>
"""


@functools.cache
def client_html() -> bytes:
    """The viser client page (~0.8 MB), read once for every session."""
    page = CLIENT_HTML.read_bytes()
    head, sep, rest = page.partition(b"</head>")
    return head + EMBED_SNIPPET + sep + rest if sep else page


def wants_viser(websocket: WebSocket) -> bool:
    """Did the browser offer the exact subprotocol of the installed viser?"""
    return SUBPROTOCOL in websocket.scope.get("subprotocols", [])


async def _browser_to_upstream(browser: WebSocket, upstream) -> None:
    while True:
        message = await browser.receive()
        if message["type"] == "websocket.disconnect":
            return
        data = message.get("bytes")
        if data is None:
            data = message.get("text")
        if data is not None:
            await upstream.send(data)


async def _upstream_to_browser(upstream, browser: WebSocket) -> None:
    async for data in upstream:
        if isinstance(data, bytes):
            await browser.send_bytes(data)
        else:
            await browser.send_text(data)


async def pipe(browser: WebSocket, port: int, host: str = "127.0.0.1",
               closing: Callable[[bool], Awaitable[tuple[int, str] | None]] | None = None,
               secret: str = "") -> None:
    """Relay an accepted browser socket to the viser server on ``port`` until either side closes.

    ``secret`` is the server's own (see ``host.py``): without it the server refuses the relay too.

    ``await closing(upstream_ended)`` is asked at the end for the browser's close code and reason
    (the view's server may have gone away with the viewer host).
    """
    async with websockets.connect(
        f"ws://{host}:{port}/",
        subprotocols=[Subprotocol(SUBPROTOCOL)],
        additional_headers={RELAY_HEADER: secret},
        max_size=MAX_MESSAGE_BYTES,
        compression=None,
        open_timeout=10,
        # The browser keeps its own connection alive; localhost needs no pings.
        ping_interval=None,
    ) as upstream:
        tasks = [
            asyncio.create_task(_browser_to_upstream(browser, upstream)),
            asyncio.create_task(_upstream_to_browser(upstream, browser)),
        ]
        try:
            done, _ = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
            upstream_ended = tasks[1] in done
            for task in done:
                # OSError: uvicorn's ClientDisconnected, a browser gone mid-send (not the upstream's fault).
                with contextlib.suppress(WebSocketDisconnect, websockets.ConnectionClosed, RuntimeError, OSError):
                    task.result()
        finally:
            for task in tasks:
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
    code, reason = (await closing(upstream_ended) if closing else None) or (1000, "")
    with contextlib.suppress(RuntimeError, WebSocketDisconnect, OSError):
        await browser.close(code, reason)
