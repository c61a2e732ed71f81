"""Logging in and out: a cookie for the browser, a bearer token for scripts."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Form, Header, Request, Response
from fastapi.security import OAuth2PasswordRequestForm
from starlette.concurrency import run_in_threadpool

from .. import devices, security
from ..deps import CurrentLogin, CurrentUser, LoginFlow, SettingsDep
from ..errors import ErrorEnvelope
from ..schemas import LoginPublic, LoginRequest, TicketPublic, TokenPublic, UserPublic

router = APIRouter(prefix="/auth", tags=["auth"])

_BUSY: dict[int | str, dict[str, Any]] = {
    429: {"model": ErrorEnvelope, "description": "Too many failed logins; `Retry-After` says when to retry."},
    503: {"model": ErrorEnvelope, "description": "Too many logins at once; retry after `Retry-After` s."}}


def _address(request: Request) -> str | None:
    return request.client.host if request.client else None


DeviceHeader = Annotated[str | None, Header(alias=devices.DEVICE_HEADER, include_in_schema=True,
                                            description="A device token from an earlier login (scripts).")]


@router.post("/login", response_model=LoginPublic, responses=_BUSY)
async def login(body: LoginRequest, request: Request, response: Response, logins: LoginFlow,
                settings: SettingsDep, device_header: DeviceHeader = None) -> LoginPublic:
    """Log in from the browser: sets the HttpOnly session cookie and the CSRF cookie.

    JSON only (a form is 415): a cross-site HTML form cannot send JSON without the browser asking first.
    """
    device = device_header or request.cookies.get(devices.DEVICE_COOKIE)
    made = await logins.log_in(body.username, body.password, _address(request), security.KIND_COOKIE, device)
    common = {"max_age": int(settings.token_ttl_s), "samesite": "lax", "secure": settings.cookie_secure,
              "path": "/"}
    response.set_cookie(security.SESSION_COOKIE, made.token, httponly=True, **common)  # type: ignore[arg-type]
    response.set_cookie(security.CSRF_COOKIE, made.csrf or "", httponly=False, **common)  # type: ignore[arg-type]
    # Only the login routes read it; it outlives logouts, since it stands for the browser, not the login.
    response.set_cookie(devices.DEVICE_COOKIE, made.device_token, httponly=True, samesite="strict",
                        secure=settings.cookie_secure, max_age=int(settings.login_device_ttl_s),
                        path=request.url.path.rsplit("/", 1)[0])
    return LoginPublic(user=UserPublic.of(made.user), csrf_token=made.csrf or "")


@router.post("/token", response_model=TokenPublic, responses=_BUSY)
async def token(form: Annotated[OAuth2PasswordRequestForm, Depends()], request: Request, logins: LoginFlow,
                settings: SettingsDep, device_header: DeviceHeader = None,
                device_token: Annotated[str | None, Form(description="A device token from an earlier login.")]
                = None) -> TokenPublic:
    """OAuth2 password flow for scripts: send it as ``Authorization: Bearer <token>``."""
    made = await logins.log_in(form.username, form.password, _address(request), security.KIND_BEARER,
                               device_token or device_header)
    return TokenPublic(access_token=made.token, expires_in=int(settings.token_ttl_s),
                       device_token=made.device_token)


@router.post("/ws-ticket", response_model=TicketPublic, status_code=201)
async def ws_ticket(login: CurrentLogin, request: Request, settings: SettingsDep) -> TicketPublic:
    """A one-use ticket for one WebSocket (``?ticket=``), valid ``DYNOLAB_WS_TICKET_TTL_S`` (30 s).

    A socket never takes the bearer in its URL: URLs are logged by every server and proxy on the way.
    The socket lives as long as this login; logging out closes it.
    """
    secret, ttl_s = settings.secret, settings.ws_ticket_ttl_s

    def issue() -> str:
        with request.app.state.db.session() as db:
            return security.issue_ticket(db, login.record, secret, ttl_s)

    return TicketPublic(ticket=await run_in_threadpool(issue), expires_in=ttl_s)


@router.post("/logout", status_code=204)
async def logout(login: CurrentLogin, request: Request, response: Response, settings: SettingsDep) -> Response:
    """End this login (cookie or token); its stream and view sockets close with 4401."""
    secret = settings.secret

    def revoke() -> str:
        with request.app.state.db.session() as db:
            return security.revoke_token(db, login.token, secret)

    token_hash = await run_in_threadpool(revoke)
    await request.app.state.sockets.close_login(token_hash, "You logged out.")
    response.status_code = 204
    response.delete_cookie(security.SESSION_COOKIE, path="/")
    response.delete_cookie(security.CSRF_COOKIE, path="/")
    return response


@router.get("/me", response_model=UserPublic)
def me(user: CurrentUser) -> UserPublic:
    """Who is logged in."""
    return UserPublic.of(user)
