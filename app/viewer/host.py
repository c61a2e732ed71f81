"""The viewer host: every viser server of the app, and their pose pump, in one child process.

Run by the app's hub as ``python -m app.viewer.host`` with pipes. At 50 watched
sessions the 50 viser event-loop threads and the pump took ~75 % of a core
inside the app, fighting the streams for its one GIL (stream p99 > 100 ms,
~16 poses/s). Here they have their own interpreter, so its GIL and the
machine's second core are theirs, and the app keeps its GIL for the streams.

Still one ``ViserServer`` per watched session, on ``127.0.0.1`` and a port the
OS picks, reached only through the app's authenticated relay; every server's
share tunnel is disabled here, where the servers live.

Any local user can connect to ``127.0.0.1``, so each server has a secret of
its own, made here and handed to the app over the pipe (never on a command
line or in the environment, which other users can read in ``/proc``). The
server answers an HTTP request or a WebSocket handshake only if it carries
the secret in the ``X-DynoLab-Relay`` header, which only the app's relay
sends; anyone else gets 403 before viser sees the request.

Protocol: one JSON object a line. The app sends requests on stdin; a request
with an ``rid`` gets one reply line ``{"rid": …, "ok": true, …}`` (or
``"ok": false, "error": …``) on stdout. Requests:

- ``open`` ``id``, ``label``, ``options`` (``SceneOptions`` fields), ``sample`` → ``port``, ``secret``
- ``configure`` ``id``, ``options`` (the student changed the load)
- ``close`` ``id`` (the server stops in the background)
- ``samples`` ``s``: ``{id: [value per SAMPLE_COLUMNS]}`` for watched, running sessions
  only, no reply; the pump poses from the newest batch and drops stale ones
- ``info`` ``id`` → ``port``, ``host``, ``share_requests``, ``tunnel_open``, ``shaft_wxyz`` (tests)

EOF on stdin means the app went away (exited, crashed or was killed): the host
stops its servers and exits, so it never outlives the app.
"""

from __future__ import annotations

import dataclasses
import hmac
import http
import logging
import os
import secrets
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import orjson
import viser
import websockets.asyncio.server

from .scene import RigScene, SceneOptions

log = logging.getLogger("app.viewer.host")

LOCALHOST = "127.0.0.1"
RELAY_HEADER = "X-DynoLab-Relay"
# The only columns the scene reads: the app sends these and nothing more.
# From the front and the encoder's end: the disc faces the camera, with the motor, the keyed shaft,
# the brake and its arm on the load cell behind it (from the brake's end the motor hid the disc).
# Far enough back that the whole bench fits the page's narrow (portrait) view: nearer, the encoder disc's
# label at the motor's far end was cut at the left edge ("…coder disc").
CAMERA_POSITION = (-0.51, -0.54, 0.33)
CAMERA_LOOK_AT = (0.03, -0.04, 0.09)
SAMPLE_COLUMNS = ("t", "position", "theta", "loadcell_force", "coil_current", "load_current", "gap")


def disable_share_url(server: viser.ViserServer, on_request: Callable[[], None] = lambda: None) -> None:
    """Make ``ShareUrlRequest`` (from any client, share button or not) open nothing.

    viser's handler looks ``server.request_share_url`` up at call time, so an
    instance attribute replaces it for every message that arrives.
    """

    def refuse_share_url(verbose: bool = True) -> None:
        log.warning("viser share URL requested on port %s and refused", server.get_port())
        on_request()
        return None

    server.request_share_url = refuse_share_url  # type: ignore[method-assign]
    server.disconnect_share_url = lambda: None  # type: ignore[method-assign]


class _SecretGate:
    """Puts a secret check in front of viser's ``process_request``.

    viser starts its server on a thread of its own, inside ``ViserServer()``,
    through ``websockets.asyncio.server.serve``: that call is wrapped (once,
    in this process) to check the header first. The constructor returns only
    once the server is bound, so the secret of the server being made is
    handed over under a lock while it runs.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._secret: str | None = None
        self._taken = False
        self._original: Callable[..., Any] | None = None

    def _install(self) -> None:
        if self._original is not None:
            return
        self._original = original = websockets.asyncio.server.serve

        def serve(handler, *args, process_request=None, **kwargs):
            secret, self._taken = self._secret, self._secret is not None
            if secret is None:  # not a server we are making: as it was
                return original(handler, *args, process_request=process_request, **kwargs)

            def check(connection, request):
                presented = request.headers.get(RELAY_HEADER, "")
                if not hmac.compare_digest(presented.encode(), secret.encode()):
                    return connection.respond(http.HTTPStatus.FORBIDDEN,
                                              "This 3D view is reached through the DynoLab app only.\n")
                return process_request(connection, request) if process_request is not None else None

            return original(handler, *args, process_request=check, **kwargs)

        websockets.asyncio.server.serve = serve  # type: ignore[assignment,misc]

    def start(self, make: Callable[[], viser.ViserServer]) -> tuple[viser.ViserServer, str]:
        """``make()`` a server that answers only requests carrying the returned secret."""
        secret = secrets.token_urlsafe(32)
        with self._lock:
            self._install()
            self._secret, self._taken = secret, False
            try:
                server = make()
            finally:
                taken, self._secret = self._taken, None
        if not taken:  # fail closed: viser changed how it starts its server
            server.stop()
            raise RuntimeError("viser did not start its server through websockets.asyncio.server.serve; "
                               "the relay secret cannot be checked, so no view server is opened")
        return server, secret


_gate = _SecretGate()


def start_server(label: str | None = None) -> tuple[viser.ViserServer, str]:
    """A viser server on localhost only, on a free port, sharing disabled, answering only its secret."""
    server, secret = _gate.start(lambda: viser.ViserServer(host=LOCALHOST, port=0, label=label, verbose=False))
    disable_share_url(server)
    server.gui.configure_theme(show_share_button=False, show_logo=False)
    # The bench has its own controls: keep viser's panel out of the picture.
    server.gui.main_panel.minimize()
    return server, secret


def options_from(fields: dict[str, Any] | None) -> SceneOptions:
    known = {f.name for f in dataclasses.fields(SceneOptions)}
    return SceneOptions(**{k: v for k, v in (fields or {}).items() if k in known})


def sample_from(values: list[Any] | None) -> dict[str, float] | None:
    """The compact row back into the mapping ``RigScene.update`` reads (absent columns left out)."""
    if values is None:
        return None
    return {k: v for k, v in zip(SAMPLE_COLUMNS, values) if v is not None}


@dataclass(eq=False)
class HostedView:
    server: viser.ViserServer
    scene: RigScene
    secret: str = field(repr=False, default="")
    share_requests: int = 0


class ViewerHost:
    """The servers of one app, by session id, and the pump that poses them."""

    def __init__(self, server_factory: Callable[[str | None], tuple[viser.ViserServer, str]] = start_server):
        self._factory = server_factory
        self._views: dict[str, HostedView] = {}
        # One lock for scene changes: the pump poses while requests open, configure and close.
        self._lock = threading.Lock()
        self._batch: dict[str, list[Any]] = {}
        self._batch_ready = threading.Condition(threading.Lock())
        self._stopping = False
        self._pump = threading.Thread(target=self._run_pump, name="viewer-pump", daemon=True)
        self._pump.start()

    # Requests -------------------------------------------------------------

    def open(self, id: str, label: str | None = None, options: dict | None = None,
             sample: list | None = None) -> dict:
        with self._lock:
            view = self._views.get(id)
        if view is None:
            server, secret = self._factory(label)
            scene = RigScene(server.scene, options_from(options))
            server.initial_camera.position, server.initial_camera.look_at = CAMERA_POSITION, CAMERA_LOOK_AT
            view = HostedView(server=server, scene=scene, secret=secret)

            def count_share_request(view: HostedView = view) -> None:
                view.share_requests += 1

            disable_share_url(server, count_share_request)
            scene.update(sample_from(sample))
            with self._lock:
                self._views[id] = view
        return {"port": view.server.get_port(), "secret": view.secret}

    def configure(self, id: str, options: dict) -> dict:
        with self._lock:
            view = self._views.get(id)
            if view is not None:
                with view.server.atomic():
                    view.scene.configure(options_from(options))
        return {}

    def close(self, id: str) -> dict:
        with self._lock:
            view = self._views.pop(id, None)
        if view is not None:  # stop() can block for seconds: never in the request loop
            threading.Thread(target=view.server.stop, name="viewer-stop", daemon=True).start()
        return {}

    def samples(self, s: dict[str, list[Any]]) -> None:
        with self._batch_ready:
            self._batch.update(s)  # newer rows replace older ones not yet posed
            self._batch_ready.notify()

    def info(self, id: str) -> dict:
        with self._lock:
            view = self._views.get(id)
            if view is None:
                return {"port": None}
            return {"port": view.server.get_port(), "host": view.server.get_host(),
                    "share_requests": view.share_requests,
                    "tunnel_open": view.server._share_tunnel is not None,
                    "shaft_wxyz": [float(v) for v in view.scene.shaft.wxyz]}

    # Pump -----------------------------------------------------------------

    def _run_pump(self) -> None:
        # Paced by the app's feeder (30 Hz, only watched, running sessions);
        # if posing falls behind, the batches in between are merged, not queued.
        while True:
            with self._batch_ready:
                while not self._batch and not self._stopping:
                    self._batch_ready.wait()
                if self._stopping:
                    return
                batch, self._batch = self._batch, {}
            self.pose(batch)

    def pose(self, batch: dict[str, list[Any]], now_s: float | None = None) -> None:
        now = time.monotonic() if now_s is None else now_s
        with self._lock:
            views = [(self._views.get(id), values) for id, values in batch.items()]
            for view, values in views:
                if view is None:
                    continue
                try:  # one broken scene must not freeze the others
                    # One frame for the scene's changes, none when nothing visibly moved.
                    view.scene.update(sample_from(values), now, batch=view.server.atomic)
                except Exception:
                    log.exception("posing a view failed")

    def shutdown(self) -> None:
        with self._batch_ready:
            self._stopping = True
            self._batch_ready.notify()
        with self._lock:
            views = list(self._views.values())
            self._views.clear()
        stoppers = [threading.Thread(target=v.server.stop, daemon=True) for v in views]
        for t in stoppers:
            t.start()
        for t in stoppers:
            t.join(timeout=5.0)


def serve(host: ViewerHost, lines, write: Callable[[bytes], None]) -> None:
    """Answer requests from ``lines`` until EOF."""
    handlers: dict[str, Callable[..., Any]] = {"open": host.open, "configure": host.configure, "close": host.close,
                "samples": host.samples, "info": host.info}
    for line in lines:
        if not line.strip():
            continue
        rid = None
        try:
            request = orjson.loads(line)
            rid = request.pop("rid", None)
            result = handlers[request.pop("op")](**request)
            reply = {"rid": rid, "ok": True, **(result or {})}
        except Exception as exc:  # a bad request is answered, never fatal
            log.exception("viewer host request failed")
            reply = {"rid": rid, "ok": False, "error": f"{type(exc).__name__}: {exc}"}
        if rid is not None:
            write(orjson.dumps(reply) + b"\n")


def main() -> None:
    logging.basicConfig(level=logging.WARNING, stream=sys.stderr,
                        format="viewer-host %(levelname)s %(name)s: %(message)s")
    out = sys.stdout.buffer
    # stdout carries replies only; viser prints a banner per server, which would
    # only be noise in the app's log (its warnings still go to stderr via logging).
    sys.stdout = open(os.devnull, "w")
    lock = threading.Lock()

    def write(data: bytes) -> None:
        with lock:
            out.write(data)
            out.flush()

    host = ViewerHost()
    try:
        serve(host, sys.stdin.buffer, write)
    except (BrokenPipeError, OSError):
        pass  # the app went away mid-reply
    finally:
        # The app is gone: exiting closes every server's socket at once, where
        # stop() would take seconds a server. os._exit skips waiting on viser's threads.
        os._exit(0)


if __name__ == "__main__":
    main()
