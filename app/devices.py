"""Device tokens (OWASP's "device cookies"): this browser or script has logged in to this account before.

A flood of wrong passwords (any local process can bind 127.0.0.x; behind a
proxy every client shares one address) fills the login queue and trips the
account's failure lock, so without this the class's own logins wait or are
refused. A login that succeeds gets a device token; a later login presenting
it for the same account skips the anonymous queue and the anonymous limits
(:mod:`app.logins`), and its failures count against the token alone, which
is locked after ``login_max_failures_per_device`` of them in a window.

The token is ``d1.<nonce>.<expires>.<signature>``: an HMAC of the account
name, the nonce and the expiry (Unix seconds) under a key derived from the
server's secret. Nothing is stored: the account name is not in the token but
in the signature, so a token is worth nothing for another account.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
from dataclasses import dataclass

DEVICE_COOKIE = "dynolab_device"
DEVICE_HEADER = "X-Device-Token"
DEVICE_FIELD = "device_token"
_VERSION = "d1"
# Its own key, derived from the server's: a device signature can never pass for a token hash.
_KEY_LABEL = b"dynolab device token v1"


@dataclass(frozen=True)
class Device:
    """A valid device token's content; ``key`` files its failures in ``login_failures``."""

    nonce: str
    expires_s: int

    @property
    def key(self) -> str:
        return f"device:{self.nonce}"


def _signature(secret: str, username: str, nonce: str, expires_s: int) -> str:
    key = hmac.new(secret.encode(), _KEY_LABEL, hashlib.sha256).digest()
    message = f"{_VERSION}\n{username}\n{nonce}\n{expires_s}".encode()
    return hmac.new(key, message, hashlib.sha256).hexdigest()


def issue(secret: str, username: str, ttl_s: float, now_s: float, nonce: str | None = None) -> str:
    """A token for ``username`` valid ``ttl_s`` from ``now_s``; pass the ``nonce`` to renew a device's."""
    nonce = nonce or secrets.token_urlsafe(16)
    expires_s = int(now_s + ttl_s)
    return f"{_VERSION}.{nonce}.{expires_s}.{_signature(secret, username, nonce, expires_s)}"


def verify(secret: str, username: str, token: str | None, now_s: float) -> Device | None:
    """The device of ``token`` if it is this account's, signed by this server and unexpired; else None."""
    if not token or len(token) > 200:
        return None
    parts = token.split(".")
    if len(parts) != 4 or parts[0] != _VERSION or not parts[2].isdigit():
        return None
    _, nonce, expires, sent = parts
    if not hmac.compare_digest(sent, _signature(secret, username, nonce, int(expires))):
        return None
    return Device(nonce, int(expires)) if int(expires) > now_s else None
