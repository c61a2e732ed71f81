"""Passwords (argon2 via pwdlib), login tokens, and CSRF.

A login is a random token: the browser keeps it in an HttpOnly cookie, a
script sends it as a bearer token. The database keeps only a keyed hash of
it. A cookie login also gets a CSRF token, which the page reads from a
non-HttpOnly cookie and echoes in ``X-CSRF-Token`` on every state-changing
request (double submit, checked against the keyed hash stored with the login).

Password checks are slow on purpose (argon2: ~120 ms of a core, 64 MiB), so
they never run inside a database session: :mod:`app.logins` reads the hash,
closes the session, checks the password on its own bounded threads, then
opens a new session to store the login.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
from datetime import UTC, datetime, timedelta

from pwdlib import PasswordHash
from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from .models import AuthToken, User, WsTicket

SESSION_COOKIE = "dynolab_session"
CSRF_COOKIE = "dynolab_csrf"
CSRF_HEADER = "X-CSRF-Token"
SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
KIND_COOKIE = "cookie"
KIND_BEARER = "bearer"
KIND_TICKET = "ticket"  # a WebSocket let in by a one-use ticket of a cookie or bearer login

_hasher = PasswordHash.recommended()
#: Threads one argon2 check keeps busy (its lanes): 4 with pwdlib's recommended parameters.
HASH_THREADS: int = getattr(getattr(_hasher.hashers[0], "_hasher", None), "parallelism", 1)
# Verified against when the username is unknown, so both cases take as long.
_DUMMY_HASH = _hasher.hash("dynolab-no-such-user")


def hash_password(password: str) -> str:
    return _hasher.hash(password)


def verify_password(password: str, password_hash: str | None) -> bool:
    if password_hash is None:
        _hasher.verify(password, _DUMMY_HASH)
        return False
    try:
        return _hasher.verify(password, password_hash)
    except Exception:  # a malformed stored hash is a failed login, not a crash
        return False


def find_user(db: Session, username: str) -> User | None:
    """The user who may log in by this name: a removed student is nobody (their logins are refused)."""
    return db.scalar(select(User).where(User.username == username, User.removed_at.is_(None)))


def digest(secret: str, token: str) -> str:
    """The keyed hash under which a token (login or CSRF) is stored."""
    return hmac.new(secret.encode(), token.encode(), hashlib.sha256).hexdigest()


def issue_token(db: Session, user: User, kind: str, secret: str, ttl_s: float) -> tuple[str, str | None]:
    """Store a new login for ``user``; return the token and, for cookies, its CSRF token.

    The INSERT is the session's first statement, so on SQLite the write lock
    is taken at once (a read first would make the transaction fail with
    "database is locked" if another login committed in between).
    """
    token = secrets.token_urlsafe(32)
    csrf = secrets.token_urlsafe(24) if kind == KIND_COOKIE else None
    now = datetime.now(UTC)
    db.add(AuthToken(token_hash=digest(secret, token), user_id=user.id, kind=kind,
                     csrf_hash=digest(secret, csrf) if csrf is not None else None,
                     created_at=now, expires_at=now + timedelta(seconds=ttl_s)))
    # Expired logins are swept when new ones are made, so the table stays small.
    db.execute(delete(AuthToken).where(AuthToken.expires_at < now))
    return token, csrf


def resolve_token(db: Session, token: str, secret: str) -> tuple[User, AuthToken] | None:
    row = db.get(AuthToken, digest(secret, token))
    if row is None or _aware(row.expires_at) < datetime.now(UTC):
        return None
    user = db.get(User, row.user_id)
    return (user, row) if user is not None else None


def revoke_token(db: Session, token: str, secret: str) -> str:
    """End the login of ``token``; returns its stored hash (what its sockets are filed under)."""
    token_hash = digest(secret, token)
    db.execute(delete(AuthToken).where(AuthToken.token_hash == token_hash))
    return token_hash


def issue_ticket(db: Session, login: AuthToken, secret: str, ttl_s: float) -> str:
    """A one-use WebSocket ticket of ``login``, valid ``ttl_s``; stored only as its keyed hash."""
    ticket = secrets.token_urlsafe(32)
    now = datetime.now(UTC)
    db.add(WsTicket(ticket_hash=digest(secret, ticket), token_hash=login.token_hash,
                    expires_at=now + timedelta(seconds=ttl_s)))
    db.execute(delete(WsTicket).where(WsTicket.expires_at < now))  # swept as new ones are made
    return ticket


def redeem_ticket(db: Session, ticket: str, secret: str) -> tuple[User, AuthToken] | None:
    """The login a ticket was issued to, if the ticket is unused and unexpired; used up either way.

    One ``DELETE … RETURNING``: of two sockets racing with one ticket, only one gets the row.
    """
    now = datetime.now(UTC)
    taken = db.execute(delete(WsTicket).where(WsTicket.ticket_hash == digest(secret, ticket))
                       .returning(WsTicket.token_hash, WsTicket.expires_at)).first()
    if taken is None or _aware(taken.expires_at) < now:
        return None
    row = db.get(AuthToken, taken.token_hash)
    if row is None or _aware(row.expires_at) < now:
        return None
    user = db.get(User, row.user_id)
    return (user, row) if user is not None else None


def csrf_matches(expected_hash: str | None, sent: str | None, secret: str) -> bool:
    if not expected_hash or not sent:
        return False
    return hmac.compare_digest(expected_hash, digest(secret, sent))


def _aware(moment: datetime) -> datetime:
    # SQLite hands back naive datetimes; everything stored is UTC.
    return moment if moment.tzinfo is not None else moment.replace(tzinfo=UTC)
