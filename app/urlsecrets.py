"""Credentials in a URL's query string, found the way the server itself reads the query.

Starlette percent-decodes a query key before it looks it up, so ``tok%65n``
and ``%74oken`` *are* ``token`` to the app, while a pattern over the raw
text sees neither; ``TOKEN`` and ``token%00`` are not ``token`` to the app but
still carry the bearer into the log. So a key is compared decoded, folded to
lower case and stripped of everything but letters and digits.
"""

from __future__ import annotations

import re
from urllib.parse import unquote_plus

#: A key holding one of these, decoded and folded, names a credential: refused on a socket, masked in a log.
CREDENTIAL_WORDS = ("token", "bearer", "auth", "jwt", "password", "passwd", "secret", "apikey", "cookie")
#: A key the log masks although the socket accepts it: the one-use ticket.
MASKED_WORDS = (*CREDENTIAL_WORDS, "ticket")
# What our tokens and tickets look like (secrets.token_urlsafe(32): 43 characters): a value of that shape
# is masked under any key, so a bearer sent as ?x=… does not reach the log either.
_OPAQUE = re.compile(r"^[A-Za-z0-9_\-.~%+/=]{32,}$")
_PAIR_SPLIT = re.compile(r"([&;])")


def folded_key(raw: str) -> str:
    """``tok%65n`` → ``token``; ``TOKEN``, ``token%00`` and ``to-ken`` → ``token`` too."""
    key = raw
    for _ in range(3):  # %2574oken is %74oken once decoded: decode until it stops changing
        decoded = unquote_plus(key)
        if decoded == key:
            break
        key = decoded
    return re.sub(r"[^a-z0-9_]", "", key.lower())


def _names(key: str, words: tuple[str, ...]) -> bool:
    plain = key.replace("_", "")
    return any(w.replace("_", "") in plain for w in words)


def credential_keys(query: str) -> list[str]:
    """The raw keys of ``query`` that name a credential (decoded and folded as above)."""
    keys = (pair.split("=", 1)[0] for pair in re.split(r"[&;]", query) if pair)
    return [k for k in keys if _names(folded_key(k), CREDENTIAL_WORDS)]


def redact_query(query: str) -> str:
    """``query`` with the value of every credential-like key masked (``***``), and any token-shaped value."""
    out = []
    for part in _PAIR_SPLIT.split(query):
        if part in ("&", ";") or not part:
            out.append(part)
            continue
        key, eq, value = part.partition("=")
        if eq and (_names(folded_key(key), MASKED_WORDS) or _OPAQUE.match(value)):
            out.append(f"{key}=***")
        elif not eq and _OPAQUE.match(key):
            out.append("***")
        else:
            out.append(part)
    return "".join(out)
