"""Which WebSockets each login holds open, so ending the login closes them (code 4401).

A stream or view socket is checked once, at its handshake; without this a
socket would keep delivering after its login was revoked. The app keeps one
:class:`LoginSockets` (``app.state.sockets``), filed by the login's stored
token hash.
"""

from __future__ import annotations

import contextlib
from collections import OrderedDict
from collections.abc import Iterator

from starlette.websockets import WebSocket, WebSocketState

from .errors import NotAuthenticated

LOGGED_OUT_CODE = 4401
# Logins ended lately, so a socket whose handshake checked its login just before the logout
# (and is filed just after it) is refused too; bounded, oldest forgotten first.
_REMEMBER_ENDED = 10_000


class LoginSockets:
    def __init__(self) -> None:
        self._open: dict[str, set[WebSocket]] = {}
        self._ended: OrderedDict[str, None] = OrderedDict()

    @contextlib.contextmanager
    def track(self, token_hash: str, websocket: WebSocket) -> Iterator[None]:
        """File ``websocket`` under its login for as long as the block runs."""
        if token_hash in self._ended:
            raise NotAuthenticated("Your login has ended; log in again.")
        self._open.setdefault(token_hash, set()).add(websocket)
        try:
            yield
        finally:
            sockets = self._open.get(token_hash)
            if sockets is not None:
                sockets.discard(websocket)
                if not sockets:
                    del self._open[token_hash]

    def count(self, token_hash: str) -> int:
        return len(self._open.get(token_hash, ()))

    async def close_login(self, token_hash: str, reason: str) -> int:
        """Close every socket of the login; their handlers end as their next send fails."""
        self._ended[token_hash] = None
        while len(self._ended) > _REMEMBER_ENDED:
            self._ended.popitem(last=False)
        closed = 0
        for websocket in list(self._open.pop(token_hash, ())):
            if websocket.application_state == WebSocketState.CONNECTED:
                with contextlib.suppress(RuntimeError, OSError):
                    await websocket.close(code=LOGGED_OUT_CODE, reason=reason)
                    closed += 1
        return closed
