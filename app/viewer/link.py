"""The app's end of the pipes to the viewer host (``python -m app.viewer.host``).

One child process for all view servers, started when the first viewer needs
it. Its stdin is ours: when the app exits, crashes or is killed, the kernel
closes it and the host sees EOF and exits, so no server outlives the app.
If the host dies, every pending and later request fails with ``HostGone``
and ``on_exit`` is called once; the hub then starts a new host for the next
viewer.
"""

from __future__ import annotations

import itertools
import logging
import os
import subprocess
import sys
import threading
from collections.abc import Callable
from concurrent.futures import Future
from pathlib import Path
from typing import Any

import orjson

log = logging.getLogger(__name__)

# The directory holding the ``app`` package this process runs, so the child
# imports the same code (a worktree, an editable install or site-packages).
_CODE_ROOT = str(Path(__file__).resolve().parents[2])
REQUEST_TIMEOUT_S = 15.0


class HostGone(RuntimeError):
    """The viewer host is not running (it exited, crashed or was never started)."""


class HostLink:
    """One running viewer host: requests with replies, one-way sends, and its end."""

    def __init__(self, on_exit: Callable[[HostLink], None] = lambda link: None,
                 command: list[str] | None = None):
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(p for p in (_CODE_ROOT, env.get("PYTHONPATH")) if p)
        self.proc = subprocess.Popen(
            # (= ``python -m app.viewer.host``, without runpy's warning about the package
            # having imported the module already)
            command or [sys.executable, "-c", "from app.viewer.host import main; main()"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env, close_fds=True,
            # Not in the app's process group: a Ctrl-C goes to the app, whose
            # shutdown (or its death: EOF) ends the host.
            start_new_session=True,
        )
        assert self.proc.stdin is not None and self.proc.stdout is not None  # both are pipes
        self._stdin, self._stdout = self.proc.stdin, self.proc.stdout
        self.pid = self.proc.pid
        self._on_exit = on_exit
        self._rids = itertools.count(1)
        self._pending: dict[int, Future] = {}
        self._lock = threading.Lock()  # guards _pending, _alive and writes to stdin
        self._alive = True
        self._reader = threading.Thread(target=self._read, name="viewer-host-reader", daemon=True)
        self._reader.start()

    @property
    def alive(self) -> bool:
        # poll() too: the relay sees its socket close before our reader sees the EOF.
        return self._alive and self.proc.poll() is None

    def wait_exit(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` for the host to exit; True if it did."""
        try:
            self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            return False
        return True

    def request(self, op: str, timeout_s: float = REQUEST_TIMEOUT_S, **fields: Any) -> dict:
        """Send one request and wait for its reply (blocks: call it off the event loop)."""
        future: Future = Future()
        with self._lock:
            if not self._alive:
                raise HostGone("the viewer host is not running")
            rid = next(self._rids)
            self._pending[rid] = future
            self._write_locked({"op": op, "rid": rid, **fields})
        reply = future.result(timeout=timeout_s)
        if not reply.pop("ok", False):
            raise RuntimeError(f"viewer host refused {op}: {reply.get('error')}")
        reply.pop("rid", None)
        return reply

    def send(self, op: str, **fields: Any) -> None:
        """A request that needs no reply (the feeder's samples); dropped if the host is gone."""
        with self._lock:
            if self._alive:
                try:
                    self._write_locked({"op": op, **fields})
                except HostGone:
                    pass  # the reader reports the exit

    def _write_locked(self, message: dict) -> None:
        try:
            self._stdin.write(orjson.dumps(message) + b"\n")
            self._stdin.flush()
        except (BrokenPipeError, OSError, ValueError) as exc:
            # The reader sees the EOF too and fails the pending requests.
            raise HostGone(f"the viewer host went away: {exc}") from exc

    def _read(self) -> None:
        for line in self._stdout:
            try:
                reply = orjson.loads(line)
            except orjson.JSONDecodeError:
                log.warning("viewer host wrote a non-reply line: %r", line[:200])
                continue
            with self._lock:
                future = self._pending.pop(reply.get("rid"), None)
            if future is not None:
                future.set_result(reply)
        self._stdout.close()
        with self._lock:
            self._alive = False
            pending, self._pending = self._pending, {}
            try:
                self._stdin.close()
            except OSError:
                pass  # broken pipe on its flush: the host is gone anyway
        for future in pending.values():
            future.set_exception(HostGone("the viewer host exited"))
        code = self.proc.wait()
        if code:
            log.warning("viewer host %s exited with code %s", self.pid, code)
        self._on_exit(self)

    def close(self, timeout_s: float = 5.0) -> None:
        """End the host: EOF on its stdin (it exits at once), killed if it does not."""
        with self._lock:
            try:
                self._stdin.close()
            except OSError:
                pass
        try:
            self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(timeout=timeout_s)
        self._reader.join(timeout=timeout_s)
