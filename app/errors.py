"""Typed errors and the one module that maps every error to one envelope.

Every HTTP error body is ``{"error": {"code", "message", "field"}}``; a
WebSocket refused for the same reason is accepted and closed with
``4000 + status`` (4401 not authenticated, 4403, 4404, 4422) and the message
as reason, because a browser cannot read the status of a refused handshake.
"""

from __future__ import annotations

import errno
import logging
import math
import sqlite3
from collections.abc import Sequence
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError, WebSocketRequestValidationError
from fastapi.responses import JSONResponse
from fastapi.routing import iter_route_contexts
from pydantic import BaseModel
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import Match
from starlette.websockets import WebSocket, WebSocketState

from sandbox import SandboxBusy, SandboxUnavailable
from sim.errors import SettingError

log = logging.getLogger(__name__)

DISK_FULL_MESSAGE = ("The server's disk is full; recordings and logins are kept, but nothing new can be "
                     "stored until space is freed. Tell your instructor.")
#: What a write on a full disk raises (EFBIG: a file-size limit, which looks the same to a recording).
FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG})
# PostgreSQL's SQLSTATE for disk_full.
_PG_DISK_FULL = "53100"


def is_disk_full(exc: BaseException) -> bool:
    """A write that met a full disk: ENOSPC/EDQUOT, SQLite's SQLITE_FULL or PostgreSQL's disk_full
    (SQLAlchemy keeps the driver's error in ``orig``)."""
    for e in (exc, exc.__cause__, getattr(exc, "orig", None)):
        if isinstance(e, OSError) and e.errno in FULL_ERRNOS:
            return True
        if isinstance(e, sqlite3.Error) and e.sqlite_errorcode == sqlite3.SQLITE_FULL:
            return True
        if getattr(e, "sqlstate", None) == _PG_DISK_FULL:
            return True
    return False


class AppError(Exception):
    """An error the API reports to its caller; subclasses fix status and code."""

    status = 500
    code = "internal"

    def __init__(self, message: str, *, field: str | None = None, code: str | None = None):
        super().__init__(message)
        self.message = message
        self.field = field
        if code is not None:
            self.code = code

    @property
    def ws_close_code(self) -> int:
        return 4000 + self.status if self.status < 1000 else 1011


class NotAuthenticated(AppError):
    status = 401
    code = "not_authenticated"


class Forbidden(AppError, PermissionError):
    status = 403
    code = "forbidden"


class CsrfRefused(Forbidden):
    code = "csrf"


class NotFound(AppError, LookupError):
    status = 404
    code = "not_found"


class Conflict(AppError):
    status = 409
    code = "conflict"


class LimitReached(Conflict):
    code = "limit"


class TooManyStreams(AppError):
    """A user or a session already has as many WebSockets open as it may (closed 4429)."""

    status = 429
    code = "too_many_streams"


class InsufficientStorage(AppError):
    """The server's disk (or the caller's storage quota) has no room for what was asked."""

    status = 507
    code = "disk_full"


class DiskFull(InsufficientStorage):
    """A write that met a full disk (a file, or the database's "database or disk is full"): 507, one log line.

    Raised where the write failed, so it reaches the handler as our own error:
    Starlette re-raises what only the catch-all handler saw, and the server then
    logs a traceback for a disk that is merely full.
    """

    def __init__(self, cause: BaseException):
        super().__init__(DISK_FULL_MESSAGE)
        self.cause = cause


class InvalidInput(AppError, ValueError):
    """The caller's input is well-formed but not acceptable; ``field`` names it."""

    status = 422
    code = "invalid"


class RetryLater(AppError):
    """A refusal that passes: the response says when to try again (``Retry-After``, whole seconds)."""

    def __init__(self, message: str, *, retry_after_s: float, field: str | None = None, code: str | None = None):
        super().__init__(message, field=field, code=code)
        self.retry_after_s = max(1, math.ceil(retry_after_s))


class TooManyRequests(RetryLater):
    status = 429
    code = "rate_limited"


class ServerBusy(RetryLater):
    status = 503
    code = "busy"


class ErrorBody(BaseModel):
    code: str
    message: str
    field: str | None = None


class ErrorEnvelope(BaseModel):
    """The shape of every error the API returns."""

    error: ErrorBody


#: What each status means to the caller. The statuses documented on every operation are derived:
#: those of the error types (AppError's subclasses, wherever defined) and of the handlers below.
STATUS_TEXT: dict[int, str] = {
    400: "Bad request", 401: "Not logged in", 403: "Not allowed, or CSRF refused",
    404: "No such resource, or not yours", 409: "Conflict with the resource's state, or a limit reached",
    413: "Too large", 415: "Not JSON",
    422: "A field is invalid: `field` names it (a setting by its dotted path)",
    429: "Too many at once; `Retry-After` says when to retry, if it passes",
    503: "Not available now (busy, a rig unreachable, no sandbox); `Retry-After` when it passes",
    507: "No room on the server's disk or in your storage quota",
}

#: Statuses the handlers here answer without an AppError: validation (422, 415), Starlette's own (400, 413),
#: SandboxUnavailable (503) and a full disk (507), with the codes they carry.
_HANDLER_CODES: dict[int, set[str]] = {400: {"bad_request"}, 413: {"too_large"},
                                       415: {"unsupported_media_type"}, 422: {"validation"},
                                       503: {"sandbox_unavailable"}, 507: {"disk_full"}}


def _error_types(cls: type[AppError] = AppError) -> list[type[AppError]]:
    found = []
    for sub in cls.__subclasses__():
        found += [sub, *_error_types(sub)]
    return found


def error_codes() -> dict[int, set[str]]:
    """Each 4xx/5xx status the API can answer with the envelope, and the ``code``s it carries there."""
    codes: dict[int, set[str]] = {s: set(c) for s, c in _HANDLER_CODES.items()}
    for cls in _error_types():
        if 400 <= cls.status < 500 or cls.status in (503, 507):  # a 500 is our bug, not a documented answer
            codes.setdefault(cls.status, set()).add(cls.code)
    return dict(sorted(codes.items()))


def envelope(status: int, code: str, message: str, field: str | None = None,
             headers: dict[str, str] | None = None) -> JSONResponse:
    body = {"error": {"code": code, "message": message, "field": field}}
    return JSONResponse(body, status_code=status, headers=headers)


def field_of(loc: Sequence[Any]) -> str | None:
    """``("body", "controller", "kp")`` → ``"controller.kp"``; query names stay as they are."""
    parts = [str(p) for p in loc]
    if parts and parts[0] in ("body", "query", "path", "header", "cookie"):
        parts = parts[1:]
    return ".".join(parts) or None


def _validation_message(errors: Sequence[dict[str, Any]]) -> tuple[str | None, str]:
    first = errors[0] if errors else {"loc": (), "msg": "invalid request"}
    field = field_of(first.get("loc", ()))
    parts = []
    for err in errors[:5]:
        name = field_of(err.get("loc", ()))
        msg = str(err.get("msg", "invalid"))
        parts.append(f"{name}: {msg}" if name else msg)
    return field, "; ".join(parts)


_HTTP_CODES = {400: "bad_request", 401: "not_authenticated", 403: "forbidden", 404: "not_found",
               405: "method_not_allowed", 413: "too_large", 415: "unsupported_media_type"}


async def _close_websocket(websocket: WebSocket, code: int, reason: str) -> None:
    if websocket.application_state == WebSocketState.CONNECTING:
        await websocket.accept()
    if websocket.application_state == WebSocketState.CONNECTED:
        await websocket.close(code=code, reason=reason.encode()[:120].decode(errors="ignore"))


async def _app_error(conn: Request | WebSocket, exc: AppError) -> JSONResponse | None:
    if isinstance(exc, DiskFull):
        # The driver's words ("database or disk is full"), not SQLAlchemy's SQL and link lines.
        log.error("disk full on %s %s: %s", getattr(conn, "method", "WS"), conn.url.path,
                  getattr(exc.cause, "orig", None) or exc.cause)
    if isinstance(conn, WebSocket):
        await _close_websocket(conn, exc.ws_close_code, exc.message)
        return None
    headers = {"WWW-Authenticate": "Bearer"} if exc.status == 401 else None
    if isinstance(exc, RetryLater):
        headers = {"Retry-After": str(exc.retry_after_s)}
    return envelope(exc.status, exc.code, exc.message, exc.field, headers)


async def _setting_error(conn: Request | WebSocket, exc: SettingError) -> JSONResponse | None:
    """sim's error, its path passed on as the field unchanged."""
    return await _app_error(conn, InvalidInput(str(exc), field=exc.path or None))


def _line_column(doc: str, pos: int) -> tuple[int, int]:
    line = doc.count("\n", 0, pos) + 1
    return line, pos - (doc.rfind("\n", 0, pos) + 1) + 1


async def _request_validation(request: Request, exc: RequestValidationError) -> JSONResponse:
    errors = exc.errors()
    for err in errors:
        loc = tuple(err.get("loc", ()))
        if err.get("type") == "json_invalid":
            doc = exc.body if isinstance(exc.body, str) else ""
            pos = loc[1] if len(loc) > 1 and isinstance(loc[1], int) else 0
            line, column = _line_column(doc, pos)
            return envelope(422, "validation", f"body: not valid JSON at line {line} column {column}", "body")
        if loc == ("body",) and isinstance(err.get("input"), bytes):
            # FastAPI hands a JSON route the raw bytes when the body is not declared JSON.
            sent = request.headers.get("content-type") or "no Content-Type"
            return envelope(415, "unsupported_media_type",
                            f"Send the body as application/json (got {sent}).", "body")
    field, message = _validation_message(errors)
    return envelope(422, "validation", message, field)


async def _websocket_validation(websocket: WebSocket, exc: WebSocketRequestValidationError) -> None:
    _, message = _validation_message(exc.errors())
    await _close_websocket(websocket, 4422, message)


def _allowed_methods(request: Request) -> list[str]:
    """Every method some route answers at this path (Starlette's 405 names only the first route's). A literal
    path (``/labs/validate``) names its own methods, as the document does, not those of a template that also
    matches it (``/labs/{lab_id}``)."""
    literal: set[str] = set()
    templated: set[str] = set()
    for route in iter_route_contexts(request.app.router.routes):  # through FastAPI's included routers
        if route.methods and route.matches(request.scope)[0] is not Match.NONE:
            (templated if "{" in (route.path or "") else literal).update(route.methods)
    return sorted(literal or templated)


async def _http_error(request: Request, exc: StarletteHTTPException) -> JSONResponse:
    code = _HTTP_CODES.get(exc.status_code, "http_error")
    message = exc.detail if isinstance(exc.detail, str) else str(exc.detail)
    headers = getattr(exc, "headers", None)
    if exc.status_code == 404 and message == "Not Found":
        message = f"No such resource: {request.url.path}"
    if exc.status_code == 405:
        allowed = _allowed_methods(request)
        headers = {**(headers or {}), "Allow": ", ".join(allowed)}
        message = f"{request.method} is not allowed here (allowed: {', '.join(allowed)})."
    return envelope(exc.status_code, code, message, headers=headers)


async def _os_error(conn: Request | WebSocket, exc: OSError) -> JSONResponse | None:
    """A file write on a full disk is a 507 like the database's; any other OSError is a bug of ours."""
    if is_disk_full(exc):
        return await _app_error(conn, DiskFull(exc))
    raise exc


async def _unexpected(request: Request, exc: Exception) -> JSONResponse:
    if is_disk_full(exc):  # one that reached us wrapped in another error
        log.error("disk full on %s %s: %s", request.method, request.url.path, exc)
        return envelope(507, "disk_full", DISK_FULL_MESSAGE)
    log.exception("unhandled error on %s %s", request.method, request.url.path, exc_info=exc)
    return envelope(500, "internal", "Something went wrong on our side; it has been logged.")


async def _sandbox_unavailable(request: Request, exc: SandboxUnavailable) -> JSONResponse:
    """No safe place to run a student's code here: refused, said why (the server never runs it unsandboxed)."""
    log.error("code task refused: %s", exc.reason)
    return envelope(503, "sandbox_unavailable", str(exc), "code")


#: When a student may try for a sandbox again: a grading job holds its slot for seconds, an idle bench one is
#: reclaimed at once, so what is left is running rigs; half a minute is about when a person would retry anyway.
SANDBOX_RETRY_S = 30.0


class SandboxesInUse(ServerBusy):
    """Every sandbox the bench may use drives a running rig (or the whole machine's are taken): 503."""

    code = "sandbox_busy"

    def __init__(self, message: str, *, retry_after_s: float = SANDBOX_RETRY_S):
        super().__init__(message, retry_after_s=retry_after_s, field="code")


async def _sandbox_busy(request: Request, exc: SandboxBusy) -> JSONResponse | None:
    """Every slot of the machine taken (the bench's and grading's together): load, said so, with when to retry."""
    return await _app_error(request, SandboxesInUse(
        f"{every_sandbox(exc.slots, 'of this server')} in use (students' controllers and grading). Try again "
        f"in {SANDBOX_RETRY_S:g} s, or use the built-in controller."))


def every_sandbox(n: int, which: str) -> str:
    """"All 4 sandboxes ``which`` are", "The one sandbox ``which`` is": a sentence's start, saying what is short."""
    return f"The one sandbox {which} is" if n == 1 else f"All {n} sandboxes {which} are"


def install(app: FastAPI) -> None:
    """Register the handlers; the only place errors become responses."""
    app.add_exception_handler(AppError, _app_error)  # type: ignore[arg-type]
    app.add_exception_handler(SettingError, _setting_error)  # type: ignore[arg-type]
    app.add_exception_handler(OSError, _os_error)  # type: ignore[arg-type]
    app.add_exception_handler(SandboxUnavailable, _sandbox_unavailable)  # type: ignore[arg-type]
    app.add_exception_handler(SandboxBusy, _sandbox_busy)  # type: ignore[arg-type]
    app.add_exception_handler(RequestValidationError, _request_validation)  # type: ignore[arg-type]
    app.add_exception_handler(WebSocketRequestValidationError, _websocket_validation)  # type: ignore[arg-type]
    app.add_exception_handler(StarletteHTTPException, _http_error)  # type: ignore[arg-type]
    app.add_exception_handler(Exception, _unexpected)
