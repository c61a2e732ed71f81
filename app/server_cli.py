"""`dynolab serve` and `dynolab user add` (added to app.cli's parser)."""

from __future__ import annotations

import argparse
import getpass
import ipaddress
import sys


def add_commands(sub: argparse._SubParsersAction) -> None:
    serve = sub.add_parser("serve", help="serve the lab (simulated rigs, SQLite in DYNOLAB_DATA_DIR)")
    serve.add_argument("--host", help="interface to bind (default 127.0.0.1, or DYNOLAB_HOST)")
    serve.add_argument("--port", type=int, help="port (default 8000, or DYNOLAB_PORT)")
    serve.add_argument("--log-level", default="info", choices=["critical", "error", "warning", "info", "debug"])
    serve.set_defaults(func=cmd_serve)

    user = sub.add_parser("user", help="manage accounts")
    users = user.add_subparsers(dest="user_command", required=True)
    add = users.add_parser("add", help="add an account; the password is read from stdin")
    add.add_argument("name", help="username")
    add.add_argument("--role", required=True, choices=["student", "instructor"])
    add.add_argument("--course", help="course name (created if new)")
    add.set_defaults(func=cmd_user_add)


def uvicorn_options(settings) -> dict:
    """What uvicorn needs to serve DynoLab as designed (also used by the tests' server)."""
    from .sockets import websocket_protocol

    # websockets-sansio: its send() waits while the socket's buffer is full, which is what keeps a slow
    # viewer from growing the server's memory (wsproto's does not wait); ours also bounds that buffer
    # and how long a client that never reads may hold it.
    return {"ws": websocket_protocol(settings.ws_send_buffer_bytes, settings.ws_stall_timeout_s),
            "ws_max_size": settings.ws_max_message_bytes,
            "ws_per_message_deflate": settings.stream_compression, "timeout_graceful_shutdown": 5}


def _loopback(host: str) -> bool:
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return host == "localhost"


def cmd_serve(args: argparse.Namespace) -> int:
    import uvicorn

    from .main import create_app
    from .settings import Settings

    overrides = {k: v for k, v in (("host", args.host), ("port", args.port)) if v is not None}
    settings = Settings(**overrides)
    if not _loopback(settings.host):
        print(f"dynolab serve: binding {settings.host}, reachable from other machines; serve it behind "
              "HTTPS and set DYNOLAB_COOKIE_SECURE=1", file=sys.stderr)
    app = create_app(settings)
    uvicorn.run(app, host=settings.host, port=settings.port, log_level=args.log_level,
                **uvicorn_options(app.state.settings))
    return 0


def _read_password() -> str:
    if sys.stdin.isatty():
        first = getpass.getpass("password: ")
        if getpass.getpass("again: ") != first:
            raise SystemExit("dynolab user add: the passwords differ")
        return first
    return sys.stdin.readline().rstrip("\r\n")


def cmd_user_add(args: argparse.Namespace) -> int:
    from .bootstrap import add_user
    from .db import Database
    from .errors import AppError
    from .settings import Settings

    settings = Settings().resolved()
    password = _read_password()
    db = Database(settings.db_url)
    try:
        db.migrate()
        with db.session() as session:
            user = add_user(session, args.name, password, args.role, args.course)
            course = f" in course {user.course_name}" if user.course_name else ""
    except AppError as exc:
        print(f"dynolab user add: {exc.message}", file=sys.stderr)
        return 1
    finally:
        db.dispose()
    print(f"added {args.role} {args.name}{course}")
    return 0
