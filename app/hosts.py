"""Answer only the Host names the server is meant to be reached by (``DYNOLAB_ALLOWED_HOSTS``).

A page on an attacker's site whose name resolves to 127.0.0.1 (DNS
rebinding) would otherwise be same-origin with a server on loopback; its
requests carry the attacker's name in ``Host``, so refusing unknown names
(400, the one error envelope; a WebSocket is refused at its handshake)
closes that door. Pure ASGI: no task per request.
"""

from __future__ import annotations

import json

from starlette.types import ASGIApp, Receive, Scope, Send


def host_name(header: str) -> str:
    """``"[::1]:8000"`` → ``"::1"``, ``"Example.org:80"`` → ``"example.org"``."""
    header = header.strip().lower()
    if header.startswith("["):
        return header[1:].split("]", 1)[0]
    return header.rsplit(":", 1)[0] if header.count(":") == 1 else header


class AllowedHosts:
    def __init__(self, app: ASGIApp, allowed: list[str]):
        self.app = app
        self.any = "*" in allowed
        self.allowed = {host_name(h) for h in allowed}

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket") or self.any:
            await self.app(scope, receive, send)
            return
        headers = dict(scope.get("headers") or [])
        name = host_name(headers.get(b"host", b"").decode("latin-1"))
        if name in self.allowed:
            await self.app(scope, receive, send)
            return
        message = (f"This server does not answer to the host name {name!r}; its operator lists the names "
                   f"it answers to in DYNOLAB_ALLOWED_HOSTS.")
        if scope["type"] == "websocket":
            await send({"type": "websocket.close", "code": 4400, "reason": "host not allowed"})
            return
        body = json.dumps({"error": {"code": "bad_host", "message": message, "field": None}}).encode()
        await send({"type": "http.response.start", "status": 400,
                    "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]})
        await send({"type": "http.response.body", "body": body})
