"""WebSockets under a class's load: how many one user and one session may hold,
and what one client that never reads may cost the server.

A client that stops reading fills its socket's kernel send buffer (which
Linux grows to ~4 MB on its own) and then holds its stream's ``send`` for
ever: 300 such clients held 1.17 GB. Here each WebSocket's send buffer is
fixed (``ws_send_buffer_bytes``) and a ``send`` that has waited
``ws_stall_timeout_s`` for room drops the connection (an abort: its
buffers are freed at once, no close frame could get through anyway).
Messages from clients are limited by uvicorn's ``ws_max_size``
(``ws_max_message_bytes``), checked on the frame header before the payload
is read, so a 15 MB message costs nothing and closes with 1009.
"""

from __future__ import annotations

import asyncio
import logging
import socket
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from uvicorn.protocols.utils import ClientDisconnected
from uvicorn.protocols.websockets.websockets_sansio_impl import WebSocketsSansIOProtocol

from .errors import TooManyStreams

log = logging.getLogger(__name__)


class SocketLimits:
    """Open WebSockets (sample streams and 3D views) by user and by session."""

    def __init__(self, per_user: int, per_session: int):
        self.per_user = per_user
        self.per_session = per_session
        self._by_user: Counter[Any] = Counter()
        self._by_session: Counter[Any] = Counter()

    def open_by(self, user_id: Any) -> int:
        return self._by_user[user_id]

    @contextmanager
    def hold(self, user_id: Any, session_id: Any) -> Iterator[None]:
        """Count one socket for the ``with`` block, or refuse it (``TooManyStreams``, closed 4429).

        The check and the count happen with no ``await`` between them, so
        concurrent opens on the event loop cannot both pass the last place.
        """
        if self._by_user[user_id] >= self.per_user:
            raise TooManyStreams(f"You have {self._by_user[user_id]} live streams or 3D views open, the most one "
                                 f"user may; close one first.")
        if self._by_session[session_id] >= self.per_session:
            raise TooManyStreams(f"This session has {self._by_session[session_id]} live streams or 3D views open, "
                                 f"the most one session may; close one first.")
        self._by_user[user_id] += 1
        self._by_session[session_id] += 1
        try:
            yield
        finally:
            for counter, key in ((self._by_user, user_id), (self._by_session, session_id)):
                counter[key] -= 1
                if counter[key] <= 0:
                    del counter[key]


def websocket_protocol(send_buffer_bytes: int, stall_timeout_s: float) -> type[asyncio.Protocol]:
    """uvicorn's ``websockets-sansio`` protocol with a fixed send buffer and a stall timeout."""

    class BoundedWebSocketProtocol(WebSocketsSansIOProtocol):
        def connection_made(self, transport: asyncio.BaseTransport) -> None:
            sock = transport.get_extra_info("socket")
            if sock is not None and send_buffer_bytes:
                # Fixed, not autotuned: 128 KiB is 1 s of the densest stream, and ~4 MB a client is what
                # autotuning lets a client that never reads pin.
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, send_buffer_bytes)
            super().connection_made(transport)

        async def send(self, message: Any) -> None:
            # The parent waits for room without limit before it writes anything.
            if not self.writable.is_set():
                try:
                    await asyncio.wait_for(self.writable.wait(), stall_timeout_s)
                except TimeoutError:
                    log.info("%s: WebSocket client read nothing for %g s with its buffer full; dropped",
                             self.client, stall_timeout_s)
                    self.transport.abort()
                    raise ClientDisconnected() from None
            await super().send(message)

    return BoundedWebSocketProtocol
