"""Dependencies as ``Annotated`` aliases: who is asking, the database, the live sessions.

Every route and every WebSocket goes through :func:`current_login` or
:func:`websocket_login`; session access goes through :func:`owned_session`,
the one place that decides who may see or change a session.
"""

from __future__ import annotations

import asyncio
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Annotated
from urllib.parse import urlsplit

from fastapi import Depends, Request, WebSocket
from fastapi.security import OAuth2PasswordBearer
from sqlalchemy.orm import Session
from starlette.requests import HTTPConnection

from . import security
from .errors import CsrfRefused, Forbidden, NotAuthenticated, NotFound
from .live.manager import LiveManager
from .live.session import LiveSession
from .logins import Logins
from .models import AuthToken, User
from .settings import Settings
from .urlsecrets import credential_keys

_oauth2 = OAuth2PasswordBearer(tokenUrl="/api/v1/auth/token", auto_error=False)


def get_settings(conn: HTTPConnection) -> Settings:
    return conn.app.state.settings


def get_db(request: Request) -> Iterator[Session]:
    with request.app.state.db.session() as db:
        yield db


def get_live(conn: HTTPConnection) -> LiveManager:
    return conn.app.state.live


def get_logins(conn: HTTPConnection) -> Logins:
    return conn.app.state.logins


def get_variant_key(conn: HTTPConnection) -> bytes:
    return conn.app.state.settings.variants_key


SettingsDep = Annotated[Settings, Depends(get_settings)]
#: The server's secret key of the students' variant draws (app.grading.sheets.variant_source).
VariantKey = Annotated[bytes, Depends(get_variant_key)]
LoginFlow = Annotated[Logins, Depends(get_logins)]
# "function": commit before the response goes out, so a client never races its own write.
DbSession = Annotated[Session, Depends(get_db, scope="function")]
Live = Annotated[LiveManager, Depends(get_live)]


@dataclass
class Login:
    user: User
    token: str
    via: str  # security.KIND_COOKIE, KIND_BEARER or (a WebSocket) KIND_TICKET
    record: AuthToken

    @property
    def token_hash(self) -> str:
        return self.record.token_hash


def _credentials(conn: HTTPConnection, bearer: str | None) -> tuple[str, str] | None:
    if bearer:
        return bearer, security.KIND_BEARER
    cookie = conn.cookies.get(security.SESSION_COOKIE)
    return (cookie, security.KIND_COOKIE) if cookie else None


def _resolve(db: Session, settings: Settings, token: str, via: str) -> Login:
    found = security.resolve_token(db, token, settings.secret)
    if found is None:
        raise NotAuthenticated("Your login has expired or is not valid; log in again.")
    user, record = found
    return Login(user=user, token=token, via=via, record=record)


_LOG_IN = "Log in first: POST /api/v1/auth/login (browser) or /api/v1/auth/token (scripts)."


def current_login(request: Request, settings: SettingsDep,
                  bearer: Annotated[str | None, Depends(_oauth2)]) -> Login:
    """The caller's login, by bearer token or by cookie; cookie logins must echo the CSRF token to change things."""
    creds = _credentials(request, bearer)
    if creds is None:
        raise NotAuthenticated(_LOG_IN)
    # A session of its own, closed at once: a route that awaits the live manager must not hold a connection.
    with request.app.state.db.session() as db:
        login = _resolve(db, settings, *creds)
    if login.via == security.KIND_COOKIE and request.method not in security.SAFE_METHODS:
        if not security.csrf_matches(login.record.csrf_hash, request.headers.get(security.CSRF_HEADER),
                                     settings.secret):
            raise CsrfRefused(f"Missing or wrong {security.CSRF_HEADER} header: send the csrf_token the login "
                              f"returned (also in the {security.CSRF_COOKIE} cookie).")
    return login


CurrentLogin = Annotated[Login, Depends(current_login)]


def current_user(login: CurrentLogin) -> User:
    return login.user


CurrentUser = Annotated[User, Depends(current_user)]


def instructor(user: CurrentUser) -> User:
    if not user.is_instructor:
        raise Forbidden("Only instructors may do this.")
    return user


Instructor = Annotated[User, Depends(instructor)]


def _same_origin(conn: HTTPConnection) -> bool:
    origin = conn.headers.get("origin")
    if origin is None:
        return True  # not a browser page: scripts send no Origin
    return urlsplit(origin).netloc.lower() == conn.headers.get("host", "").lower()


async def websocket_login(websocket: WebSocket) -> Login:
    """The same check for WebSockets: a one-use ``?ticket=``, an Authorization bearer header, or the cookie.

    Never a bearer in the URL: URLs are logged by every server and proxy on the way. A query key that names
    a credential once decoded (``token``, ``tok%65n``, ``TOKEN``, ``token%00``, …) is refused, valid or not.
    A cookie-authenticated socket must come from this site's own pages (browsers send cookies on cross-site
    WebSockets; Origin tells them apart); a ticket is no ambient credential, so it may come from anywhere.
    Failing, the socket is closed with 4401 (or 4403) by the error handler.
    """
    query = websocket.scope.get("query_string", b"").decode("latin-1")
    if credential_keys(query):
        raise NotAuthenticated("A WebSocket takes no token in its URL (it would be logged): get a one-use ticket "
                               "from POST /api/v1/auth/ws-ticket and send ?ticket=, or send an Authorization: "
                               "Bearer header.")
    app = websocket.app
    ticket = websocket.query_params.get("ticket")
    if ticket:
        def redeem() -> Login:
            with app.state.db.session() as db:
                found = security.redeem_ticket(db, ticket, app.state.settings.secret)
            if found is None:
                raise NotAuthenticated("This WebSocket ticket is used, expired or not valid: get a new one "
                                       "(POST /api/v1/auth/ws-ticket) just before connecting.")
            return Login(user=found[0], token="", via=security.KIND_TICKET, record=found[1])

        return await asyncio.to_thread(redeem)
    header = websocket.headers.get("authorization", "")
    token = header[7:].strip() if header.lower().startswith("bearer ") else None
    creds = _credentials(websocket, token)
    if creds is None:
        raise NotAuthenticated(_LOG_IN)
    if creds[1] == security.KIND_COOKIE and not _same_origin(websocket):
        raise Forbidden("Cross-site WebSocket refused.")

    def lookup() -> Login:
        with app.state.db.session() as db:
            return _resolve(db, app.state.settings, *creds)

    return await asyncio.to_thread(lookup)


WebSocketLogin = Annotated[Login, Depends(websocket_login)]


def owned_session(live: LiveManager, session_id: str, user: User, *, write: bool = False) -> LiveSession:
    """The session if ``user`` may see it (``write``: change it).

    Owners may do anything; instructors may watch (not change) the sessions
    of their course. Anyone else gets 404, as for an unknown id, so ids
    cannot be probed.
    """
    session = live.get(session_id)
    if session is not None:
        if session.owner_id == user.id:
            return session
        if user.is_instructor and user.course_id is not None and session.course_id == user.course_id:
            if write:
                raise Forbidden("Instructors may watch their students' sessions but not change them.")
            return session
    raise NotFound(f"No session {session_id}.")
