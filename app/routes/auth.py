"""Logging in and out: a cookie for the browser, a bearer token for scripts."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Request, Response
from fastapi.security import OAuth2PasswordRequestForm

from .. import security
from ..deps import CurrentLogin, CurrentUser, DbSession, SettingsDep
from ..errors import NotAuthenticated, UnsupportedMediaType
from ..schemas import LoginPublic, LoginRequest, TokenPublic, UserPublic

router = APIRouter(prefix="/auth", tags=["auth"])

_BAD_LOGIN = "Wrong username or password."


@router.post("/login", response_model=LoginPublic)
def login(body: LoginRequest, request: Request, response: Response, db: DbSession,
          settings: SettingsDep) -> LoginPublic:
    """Log in from the browser: sets the HttpOnly session cookie and the CSRF cookie."""
    # JSON only: a cross-site HTML form cannot send it without the browser asking first.
    if request.headers.get("content-type", "").split(";")[0].strip() != "application/json":
        raise UnsupportedMediaType("Send the login as application/json.")
    user = security.authenticate(db, body.username, body.password)
    if user is None:
        raise NotAuthenticated(_BAD_LOGIN, code="bad_credentials")
    token, csrf = security.issue_token(db, user, security.KIND_COOKIE, settings.secret_key.get_secret_value(),
                                       settings.token_ttl_s)
    common = {"max_age": int(settings.token_ttl_s), "samesite": "lax", "secure": settings.cookie_secure,
              "path": "/"}
    response.set_cookie(security.SESSION_COOKIE, token, httponly=True, **common)
    response.set_cookie(security.CSRF_COOKIE, csrf, httponly=False, **common)
    return LoginPublic(user=UserPublic.of(user), csrf_token=csrf)


@router.post("/token", response_model=TokenPublic)
def token(form: Annotated[OAuth2PasswordRequestForm, Depends()], db: DbSession,
          settings: SettingsDep) -> TokenPublic:
    """OAuth2 password flow for scripts: send it as ``Authorization: Bearer <token>``."""
    user = security.authenticate(db, form.username, form.password)
    if user is None:
        raise NotAuthenticated(_BAD_LOGIN, code="bad_credentials")
    access, _ = security.issue_token(db, user, security.KIND_BEARER, settings.secret_key.get_secret_value(),
                                     settings.token_ttl_s)
    return TokenPublic(access_token=access, expires_in=int(settings.token_ttl_s))


@router.post("/logout", status_code=204)
def logout(login: CurrentLogin, response: Response, db: DbSession, settings: SettingsDep) -> Response:
    """End this login (cookie or token)."""
    security.revoke_token(db, login.token, settings.secret_key.get_secret_value())
    response.status_code = 204
    response.delete_cookie(security.SESSION_COOKIE, path="/")
    response.delete_cookie(security.CSRF_COOKIE, path="/")
    return response


@router.get("/me", response_model=UserPublic)
def me(user: CurrentUser) -> UserPublic:
    """Who is logged in."""
    return UserPublic.of(user)
