"""One viser server per watched session: started by its first viewer, stopped
some time after its last, posed at ~30 Hz from the session's newest sample
only while a browser is connected to it.

viser 1.1 traps handled here, once, for every server (see the notes on viser):
the default host is every interface, so each server binds ``127.0.0.1`` on a
port the OS picks; and any client may send ``ShareUrlRequest``, which would
open a public tunnel past every check, so ``request_share_url`` is replaced.
"""

from __future__ import annotations

import asyncio
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import viser

from .scene import RigScene, SceneOptions

log = logging.getLogger(__name__)

LOCALHOST = "127.0.0.1"
OPTIONS_PERIOD_S = 1.0


class WatchedSession(Protocol):
    """What the view needs of a live session (``app.live``'s ``LiveSession``)."""

    id: Any
    rig: str

    def latest(self) -> dict[str, float] | None: ...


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


def start_server(label: str | None = None) -> viser.ViserServer:
    """A viser server on localhost only, on a free port, with sharing disabled."""
    server = viser.ViserServer(host=LOCALHOST, port=0, label=label, verbose=False)
    disable_share_url(server)
    server.gui.configure_theme(show_share_button=False, show_logo=False)
    # The bench has its own controls: keep viser's panel out of the picture.
    server.gui.main_panel.minimize()
    return server


def default_options(session: WatchedSession) -> SceneOptions:
    return SceneOptions(rig=getattr(session, "rig", "fractional"))


@dataclass(eq=False)
class Viewer:
    """A running viser server and the scene it shows for one session."""

    session: WatchedSession
    server: viser.ViserServer
    scene: RigScene
    connections: int = 0
    idle_since_s: float = 0.0
    share_requests: int = 0
    last_t: float | None = field(default=None, repr=False)
    options_due_s: float = field(default=0.0, repr=False)

    @property
    def port(self) -> int:
        return self.server.get_port()

    @property
    def watched(self) -> bool:
        """True while at least one browser socket is relayed to this server.

        (viser's own ``get_clients()`` counts a browser only after its first
        camera message, so the relay's count is the earlier, surer signal.)
        """
        return self.connections > 0


class ViewerHub:
    """All view servers of one app. ``acquire``/``release`` bracket each proxied socket.

    ``linger_s`` keeps a server through a page reload; ``is_gone(session)``
    says the session was deleted, which stops its server at the next tick.
    """

    def __init__(
        self,
        *,
        rate_hz: float = 30.0,
        linger_s: float = 30.0,
        options_for: Callable[[WatchedSession], SceneOptions] = default_options,
        is_gone: Callable[[WatchedSession], bool] = lambda session: False,
        clock: Callable[[], float] = time.monotonic,
        server_factory: Callable[[str | None], viser.ViserServer] = start_server,
    ):
        if rate_hz <= 0 or linger_s < 0:
            raise ValueError("rate_hz must be positive and linger_s non-negative")
        self.period_s = 1.0 / rate_hz
        self.linger_s = linger_s
        self._options_for = options_for
        self._is_gone = is_gone
        self._clock = clock
        self._factory = server_factory
        self._viewers: dict[Any, Viewer] = {}
        self._lock = threading.Lock()
        self._start_lock = threading.Lock()
        self._stop = threading.Event()
        self._pump: threading.Thread | None = None
        self._stoppers: list[threading.Thread] = []

    def get(self, session_id: Any) -> Viewer | None:
        with self._lock:
            return self._viewers.get(session_id)

    def __len__(self) -> int:
        with self._lock:
            return len(self._viewers)

    async def acquire(self, session: WatchedSession) -> Viewer:
        """The session's viewer, its server started if need be, counted as watched."""
        return await asyncio.to_thread(self.acquire_blocking, session)

    def acquire_blocking(self, session: WatchedSession) -> Viewer:
        # Starting takes ~0.1 s; one lock keeps two first viewers from starting two servers.
        with self._start_lock:
            with self._lock:
                viewer = self._viewers.get(session.id)
                if viewer is not None:
                    viewer.connections += 1
                    return viewer
            viewer = self._start(session)
            with self._lock:
                viewer.connections = 1
                self._viewers[session.id] = viewer
            self._ensure_pump()
            return viewer

    def release(self, viewer: Viewer) -> None:
        """One proxied socket of ``viewer`` closed; the server lingers, then stops."""
        with self._lock:
            viewer.connections = max(viewer.connections - 1, 0)
            if viewer.connections == 0:
                viewer.idle_since_s = self._clock()

    async def forget(self, session_id: Any) -> None:
        """Stop a session's server now (the session was deleted)."""
        with self._lock:
            viewer = self._viewers.pop(session_id, None)
        if viewer is not None:
            await asyncio.to_thread(viewer.server.stop)

    def close(self) -> None:
        """Stop the pump and every server; blocks, so call it off the event loop."""
        self._stop.set()
        if self._pump is not None:
            self._pump.join(timeout=5.0)
        with self._lock:
            viewers = list(self._viewers.values())
            self._viewers.clear()
        stoppers = [threading.Thread(target=v.server.stop, daemon=True) for v in viewers]
        for t in stoppers:
            t.start()
        for t in stoppers + self._stoppers:
            t.join(timeout=10.0)

    def _start(self, session: WatchedSession) -> Viewer:
        server = self._factory(f"DynoLab session {session.id}")
        scene = RigScene(server.scene, self._options_for(session))
        server.initial_camera.position = (0.26, -0.56, 0.33)
        server.initial_camera.look_at = (0.01, -0.02, 0.08)
        viewer = Viewer(session=session, server=server, scene=scene)

        def count_share_request() -> None:
            viewer.share_requests += 1

        disable_share_url(server, count_share_request)
        scene.update(session.latest())
        return viewer

    def _ensure_pump(self) -> None:
        if self._pump is None or not self._pump.is_alive():
            self._stop.clear()
            self._pump = threading.Thread(target=self._run, name="viewer-pump", daemon=True)
            self._pump.start()

    def _run(self) -> None:
        next_tick = self._clock()
        while not self._stop.is_set():
            self.tick()
            next_tick += self.period_s
            delay = next_tick - self._clock()
            if delay < 0:  # fell behind: skip the missed ticks rather than burst
                next_tick = self._clock()
                delay = 0.0
            self._stop.wait(delay)

    def tick(self) -> None:
        """Pose every watched scene once; stop servers idle past ``linger_s`` or whose session went."""
        now = self._clock()
        expired: list[Viewer] = []
        with self._lock:
            for key, viewer in list(self._viewers.items()):
                idle = viewer.connections == 0 and now - viewer.idle_since_s >= self.linger_s
                if idle or self._is_gone(viewer.session):
                    expired.append(self._viewers.pop(key))
            viewers = list(self._viewers.values())
        for viewer in viewers:
            try:
                self._pose(viewer, now)
            except Exception:  # one broken scene must not freeze the others
                log.exception("posing the view of session %s failed", viewer.session.id)
        for viewer in expired:
            stopper = threading.Thread(target=viewer.server.stop, name="viewer-stop", daemon=True)
            stopper.start()
            self._stoppers = [t for t in self._stoppers if t.is_alive()] + [stopper]

    def _pose(self, viewer: Viewer, now: float) -> None:
        if not viewer.watched:
            return
        if now >= viewer.options_due_s:  # the student may have changed the load
            viewer.options_due_s = now + OPTIONS_PERIOD_S
            options = self._options_for(viewer.session)
            if options != viewer.scene.options:
                with viewer.server.atomic():
                    viewer.scene.configure(options)
        sample = viewer.session.latest()
        if sample is None:
            return
        t = sample.get("t")
        if t is not None and t == viewer.last_t:
            return  # the rig is stopped: nothing moved
        viewer.last_t = t
        # One frame for the scene's changes; no frame (and no wake-up of the
        # server's thread) when nothing visibly moved.
        viewer.scene.update(sample, now, batch=viewer.server.atomic)
