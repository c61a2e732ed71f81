"""One viser server per watched session, in the viewer host process: started by
its first viewer, stopped some time after its last, posed at ~30 Hz from the
session's newest sample only while a browser is connected to it.

The servers and their pump run in one child process (``host.py``, reached
through ``link.py``) so that viser's event loops use the second core and a GIL
of their own; this process only keeps the count of viewers and, 30 times a
second, sends the host a few columns of each watched, running session's
newest sample. The host binds every server to ``127.0.0.1`` on a port the OS
picks and disables its share tunnel.
"""

from __future__ import annotations

import asyncio
import dataclasses
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from .host import SAMPLE_COLUMNS
from .link import HostGone, HostLink
from .scene import SceneOptions

log = logging.getLogger(__name__)

OPTIONS_PERIOD_S = 1.0
HOST_GONE_REASON = "the 3D view's server stopped; reload the page to restart it"


class WatchedSession(Protocol):
    """What the view needs of a live session (``app.live``'s ``LiveSession``)."""

    id: Any
    rig: str

    def latest(self) -> dict[str, float] | None: ...


def view_title(session: WatchedSession) -> str:
    """The view's title (its tab and panel): the session's name, as the student gave it."""
    name = getattr(session, "name", "") or f"{getattr(session, 'rig', 'rig')} session {str(session.id)[:8]}"
    return f"{name} — DynoLab 3D view"


def default_options(session: WatchedSession) -> SceneOptions:
    return SceneOptions(rig=getattr(session, "rig", "fractional"))


def compact(sample: dict[str, float] | None) -> list[Any] | None:
    """Only the columns the scene reads, in the host's order (absent ones ``None``)."""
    if sample is None:
        return None
    return [sample.get(k) for k in SAMPLE_COLUMNS]


@dataclass(eq=False)
class Viewer:
    """One session's view server in the host: its port and who watches it."""

    session: WatchedSession
    port: int
    link: HostLink = field(repr=False)
    #: What the relay presents to the server (``X-DynoLab-Relay``); the server refuses anyone without it.
    secret: str = field(default="", repr=False)
    options: SceneOptions = field(default_factory=SceneOptions)
    connections: int = 0
    idle_since_s: float = 0.0
    last_t: float | None = field(default=None, repr=False)
    options_due_s: float = field(default=0.0, repr=False)

    @property
    def key(self) -> str:
        return str(self.session.id)

    @property
    def watched(self) -> bool:
        """True while at least one browser socket is relayed to this server.

        (viser's own ``get_clients()`` counts a browser only after its first
        camera message, so the relay's count is the earlier, surer signal.)
        """
        return self.connections > 0

    @property
    def host_alive(self) -> bool:
        return self.link.alive


class ViewerHub:
    """All view servers of one app. ``acquire``/``release`` bracket each proxied socket.

    ``linger_s`` keeps a server through a page reload; ``is_gone(session)``
    says the session was deleted, which stops its server at the next tick.
    The host process is started by the first viewer and again by the first
    viewer after it died (its viewers are dropped when it does).
    """

    def __init__(
        self,
        *,
        rate_hz: float = 30.0,
        linger_s: float = 30.0,
        options_for: Callable[[WatchedSession], SceneOptions] = default_options,
        is_gone: Callable[[WatchedSession], bool] = lambda session: False,
        clock: Callable[[], float] = time.monotonic,
        link_factory: Callable[..., HostLink] = HostLink,
    ):
        if rate_hz <= 0 or linger_s < 0:
            raise ValueError("rate_hz must be positive and linger_s non-negative")
        self.period_s = 1.0 / rate_hz
        self.linger_s = linger_s
        self._options_for = options_for
        self._is_gone = is_gone
        self._clock = clock
        self._link_factory = link_factory
        self.link: HostLink | None = None
        self._viewers: dict[Any, Viewer] = {}
        self._lock = threading.Lock()
        self._start_lock = threading.Lock()
        self._stop = threading.Event()
        self._feeder: threading.Thread | None = None

    def get(self, session_id: Any) -> Viewer | None:
        with self._lock:
            return self._viewers.get(session_id)

    def __len__(self) -> int:
        with self._lock:
            return len(self._viewers)

    def info(self, session_id: Any) -> dict:
        """What the host says of a session's server (port, host, share requests, shaft pose)."""
        link = self.link
        if link is None:
            raise HostGone("the viewer host is not running")
        return link.request("info", id=str(session_id))

    async def acquire(self, session: WatchedSession) -> Viewer:
        """The session's viewer, its server started if need be, counted as watched."""
        return await asyncio.to_thread(self.acquire_blocking, session)

    def acquire_blocking(self, session: WatchedSession) -> Viewer:
        # Starting takes ~0.1 s; one lock keeps two first viewers from starting two servers.
        with self._start_lock:
            with self._lock:
                viewer = self._viewers.get(session.id)
                if viewer is not None and viewer.host_alive:
                    viewer.connections += 1
                    return viewer
            link = self._ensure_host()
            options = self._options_for(session)
            sample = session.latest()
            reply = link.request("open", id=str(session.id), label=view_title(session),
                                 options=dataclasses.asdict(options), sample=compact(sample))
            viewer = Viewer(session=session, port=int(reply["port"]), link=link, secret=reply["secret"],
                            options=options,
                            connections=1, last_t=(sample or {}).get("t"),
                            options_due_s=self._clock() + OPTIONS_PERIOD_S)
            with self._lock:
                self._viewers[session.id] = viewer
            self._ensure_feeder()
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
            await asyncio.to_thread(self._close_server, viewer)

    def close(self) -> None:
        """Stop the feeder and the host (with every server); blocks, so call it off the event loop."""
        self._stop.set()
        if self._feeder is not None:
            self._feeder.join(timeout=5.0)
        with self._lock:
            self._viewers.clear()
            link, self.link = self.link, None
        if link is not None:
            link.close()

    def _ensure_host(self) -> HostLink:
        with self._lock:
            link = self.link
        if link is None or not link.alive:
            link = self._link_factory(on_exit=self._host_exited)
            with self._lock:
                self.link = link
        return link

    def _host_exited(self, link: HostLink) -> None:
        """The host died (or was closed): its servers went with it."""
        with self._lock:
            lost = [k for k, v in self._viewers.items() if v.link is link]
            for key in lost:
                del self._viewers[key]
        if lost and not self._stop.is_set():
            log.warning("the viewer host (pid %s) exited; %d view(s) closed", link.pid, len(lost))

    def _close_server(self, viewer: Viewer) -> None:
        try:
            viewer.link.request("close", id=viewer.key)
        except HostGone:
            pass  # it is gone with the host

    def _ensure_feeder(self) -> None:
        if self._feeder is None or not self._feeder.is_alive():
            self._stop.clear()
            self._feeder = threading.Thread(target=self._run, name="viewer-feeder", daemon=True)
            self._feeder.start()

    def _run(self) -> None:
        next_tick = self._clock()
        while not self._stop.is_set():
            try:
                self.tick()
            except Exception:  # the feeder must outlive one bad tick
                log.exception("viewer feeder tick failed")
            next_tick += self.period_s
            delay = next_tick - self._clock()
            if delay < 0:  # fell behind: skip the missed ticks rather than burst
                next_tick = self._clock()
                delay = 0.0
            self._stop.wait(delay)

    def tick(self) -> None:
        """Send the host the newest samples of the watched sessions; stop idle or deleted ones' servers."""
        now = self._clock()
        expired: list[Viewer] = []
        with self._lock:
            for key, viewer in list(self._viewers.items()):
                idle = viewer.connections == 0 and now - viewer.idle_since_s >= self.linger_s
                if idle or self._is_gone(viewer.session):
                    expired.append(self._viewers.pop(key))
            watched = [v for v in self._viewers.values() if v.watched]
        batch: dict[str, list[Any]] = {}
        for viewer in watched:
            try:
                row = self._newest(viewer, now)
            except Exception:  # one broken session must not freeze the others
                log.exception("reading the view of session %s failed", viewer.session.id)
                continue
            if row is not None:
                batch[viewer.key] = row
        link = self.link
        if batch and link is not None:
            # One line for all sessions; one-way, so a busy host never stalls this thread.
            link.send("samples", s=batch)
        for viewer in expired:
            try:
                viewer.link.send("close", id=viewer.key)
            except HostGone:
                pass

    def _newest(self, viewer: Viewer, now: float) -> list[Any] | None:
        if now >= viewer.options_due_s:  # the student may have changed the load
            viewer.options_due_s = now + OPTIONS_PERIOD_S
            options = self._options_for(viewer.session)
            if options != viewer.options:
                viewer.options = options
                viewer.link.send("configure", id=viewer.key, options=dataclasses.asdict(options))
        sample = viewer.session.latest()
        if sample is None:
            return None
        t = sample.get("t")
        if t is not None and t == viewer.last_t:
            return None  # the rig is stopped: nothing moved, nothing to send
        viewer.last_t = t
        return compact(sample)
