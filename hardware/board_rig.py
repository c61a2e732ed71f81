"""A physical rig as one row of sim.batch's interface: :class:`BoardRig` and :func:`connect`."""

from __future__ import annotations

import atexit
import math
import multiprocessing as mp
import weakref
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from sim.rigs.fractional.batch import COLUMNS, SessionConfig

from . import realtime
from .limits import SafetyLimits
from .link import LinkError
from .shared_rows import STATES, SharedRows

#: Rows the shared ring holds: 65 s at 1 kHz between two advance() calls before the oldest are lost.
RING_ROWS = 1 << 16
_CONNECT_TIMEOUT_S = 30.0
_OPEN: weakref.WeakSet[BoardRig] = weakref.WeakSet()


@dataclass(frozen=True)
class LoopTiming:
    """How well the loop kept time in this run (since connect or reset): the data a run records."""

    period_s: float
    samples: int
    jitter_p50_s: float
    jitter_p99_s: float
    latency_p50_s: float
    latency_p99_s: float
    missed_deadlines: int
    lost_frames: int
    free_running: bool

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class RigStatus:
    link: str  #: connecting | running | faulted | closed
    fault: str | None
    board: dict[str, Any]
    timing: LoopTiming
    crc_errors: int
    bad_frames: int
    garbage_bytes: int
    reordered_frames: int
    ring_overruns: int
    clamps: int
    clamp_counts: dict[str, int] = field(default_factory=dict)
    last_clamp: str | None = None
    link_rtt_s: float = math.nan
    reconnects: int = 0
    brake_temperature_c: float = math.nan

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


class BoardRig:
    """One physical fractional rig behind its board, as a batch of one row (sim.batch's interface).

    ``advance(n_steps)`` returns the rows the loop measured since the last call,
    shape ``(1, m, len(COLUMNS))``: the board keeps real time, so ``m`` is what
    arrived (about the wall time since the last call over the period), not
    ``n_steps``; ``m`` is 0 when nothing arrived. Columns the board cannot
    measure (``theta``, ``omega``, ``disturbance``, ``brake_torque``,
    ``coil_current``) are NaN. A faulted rig returns no new rows; the rows
    measured before the fault have been returned or are still to come.
    """

    def __init__(self, address: str, config: SessionConfig, limits: SafetyLimits | None = None,
                 options: dict[str, Any] | None = None):
        self.address = address
        self.configs: list[SessionConfig] = [config]
        self.limits = limits or SafetyLimits()
        self._options = dict(options or {})
        self._rows = SharedRows(RING_ROWS, len(COLUMNS))
        self._fault: str | None = None
        self._board: dict[str, Any] = {}
        self._last_clamp: str | None = None
        self._clamp_counts: dict[str, int] = {}
        self._overruns = 0
        self._closed = False
        self._reset_at: int | None = None
        ctx = mp.get_context("forkserver")
        # Children fork from a server that has imported the loop already: a rig connects in tens of ms, and
        # forking never copies the web server's threads.
        ctx.set_forkserver_preload(["hardware.preload"])
        self._conn, child = ctx.Pipe()
        self._process = ctx.Process(target=realtime.run, name="dynolab-rig-loop", daemon=True,
                                    args=(child, self._rows.name, RING_ROWS, address, config, self.limits,
                                          self._options))
        self._process.start()
        child.close()
        _OPEN.add(self)
        try:
            self._wait_ready()
        except LinkError:
            self.close()
            raise

    # ---- sim.batch's interface -------------------------------------------------------------

    @property
    def n_sessions(self) -> int:
        return 1

    def configure(self, i: int, config: SessionConfig) -> None:
        """The new setup from the next period on (a new control period reconfigures the board)."""
        self._row(i)
        self.configs[0] = config
        self._send("configure", config)

    def reset(self, i: int) -> None:
        """t = 0 and the encoder's zero here, controller state cleared, timing statistics restarted. The shaft
        is not put at rest: it slows as the new command and friction make it."""
        self._row(i)
        self._reset_at = None
        self._send("reset")
        # Wait for the loop to apply it, so the next advance() starts at t = 0 as a simulated row's does.
        self._wait(lambda: self._reset_at is not None or self._fault is not None, 2.0)
        if self._reset_at is not None:
            self._rows.read_count = max(self._rows.read_count, self._reset_at)

    def advance(self, n_steps: int, out: np.ndarray | None = None) -> np.ndarray:
        if n_steps < 0:
            raise ValueError("n_steps must be non-negative")
        self._drain()
        rows, lost = self._rows.take()
        self._overruns += lost
        if out is not None and out.shape[1] >= len(rows):
            out[0, : len(rows)] = rows
            return out[:, : len(rows)]
        return rows[np.newaxis]

    def faulted(self) -> np.ndarray:
        self._drain()
        return np.array([self._fault is not None])

    def take(self, rows: Sequence[int]) -> BoardRig:
        if list(rows) != [0]:
            raise IndexError(f"a hardware rig has one row; take([0]) is the only selection, got {list(rows)}")
        return self

    def joined(self, others: Sequence[Any]) -> BoardRig:
        raise TypeError("a BoardRig is one physical rig: it cannot join other rows into a batch; "
                        "step it on its own (the live scheduler gives each hardware session its own group)")

    # ---- hardware ---------------------------------------------------------------------------

    def status(self) -> RigStatus:
        self._drain()
        r = self._rows
        state = STATES[int(r.get("state"))]
        return RigStatus(
            link=state, fault=self._fault, board=dict(self._board), timing=self.timing(),
            crc_errors=int(r.get("crc_errors")), bad_frames=int(r.get("bad_frames")),
            garbage_bytes=int(r.get("garbage_bytes")), reordered_frames=int(r.get("reordered_frames")),
            ring_overruns=self._overruns, clamps=int(r.get("clamps")), clamp_counts=dict(self._clamp_counts),
            last_clamp=self._last_clamp, link_rtt_s=r.get("link_rtt_s"), reconnects=int(r.get("reconnects")),
            brake_temperature_c=r.get("brake_temperature_c"))

    def timing(self) -> LoopTiming:
        r = self._rows
        return LoopTiming(period_s=r.get("period_s"), samples=int(r.get("run_samples")),
                          jitter_p50_s=r.percentile(r.jitter, 50), jitter_p99_s=r.percentile(r.jitter, 99),
                          latency_p50_s=r.percentile(r.latency, 50), latency_p99_s=r.percentile(r.latency, 99),
                          missed_deadlines=int(r.get("missed_deadlines")), lost_frames=int(r.get("lost_frames")),
                          free_running=bool(r.get("free_running")))

    def estop(self) -> None:
        """Stop the rig now: the board latches its e-stop (motor 0 V, brake released); the rig is faulted
        until :meth:`reconnect`."""
        self._send("estop")
        self._wait(lambda: self._fault is not None, 2.0)

    def reconnect(self) -> None:
        """After a fault: handshake and configure again, and go on recording (t carries on). Raises
        :class:`~hardware.link.LinkError` if the board is still unreachable (the rig stays faulted)."""
        self._drain()
        if self._fault is None:
            return
        self._fault = None
        self._send("reconnect")
        self._wait_ready()

    def close(self) -> None:
        """Stop the rig (motor 0 V, brake released), close the link, end the loop's process."""
        if self._closed:
            return
        self._closed = True
        _OPEN.discard(self)
        try:
            self._conn.send(("close",))
        except (OSError, BrokenPipeError):
            pass
        self._process.join(5.0)
        if self._process.is_alive():
            self._process.kill()
            self._process.join(1.0)
        self._drain()
        self._conn.close()
        self._rows.close()

    def __enter__(self) -> BoardRig:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---- plumbing ---------------------------------------------------------------------------

    def _row(self, i: int) -> None:
        if i != 0:
            raise IndexError(f"a hardware rig has one row (0), got {i}")

    def _send(self, *message: Any) -> None:
        self._conn.send(message)

    def _drain(self) -> None:
        try:
            while self._conn.poll():
                self._handle(self._conn.recv())
        except (EOFError, OSError):
            if self._fault is None and self._process.exitcode not in (None, 0):
                self._fault = f"the rig's real-time process died (exit code {self._process.exitcode})"

    def _handle(self, message: tuple[Any, ...]) -> None:
        kind = message[0]
        if kind == "ready":
            self._board = message[1]
            self._fault = None
        elif kind == "fault":
            self._fault = message[1]
        elif kind == "reset":
            self._reset_at = int(message[1])
        elif kind == "clamp":
            self._last_clamp, self._clamp_counts = message[1], message[2]

    def _wait(self, done: Any, timeout_s: float) -> bool:
        deadline = timeout_s
        while deadline > 0:
            if done():
                return True
            if self._conn.poll(0.05):
                self._handle(self._conn.recv())
            deadline -= 0.05
        return bool(done())

    def _wait_ready(self) -> None:
        """Until the loop reports the board ready, or a fault (raised as a LinkError, the rig faulted)."""
        self._board = {}
        got = {}

        def answered() -> bool:
            got["ok"] = bool(self._board) or self._fault is not None
            return got["ok"]

        if not self._wait(answered, _CONNECT_TIMEOUT_S):
            self._fault = f"no answer from the rig's real-time process within {_CONNECT_TIMEOUT_S:.0f} s"
        if self._fault is not None:
            raise LinkError(self._fault)


def connect(address: str, config: SessionConfig, limits: SafetyLimits | None = None,
            **options: Any) -> BoardRig:
    """Open the rig board at ``address`` (a serial device path, or ``socket://127.0.0.1:PORT``), handshake,
    declare the configuration and limits, and start closing the loop. Raises :class:`~hardware.link.LinkError`
    (the message says what failed) if the board cannot be reached or speaks another protocol version.

    ``options``: ``watchdog_ms`` (50), ``link_timeout_s`` (0.1), ``max_bad_frames_per_s`` (20),
    ``handshake_timeout_s`` (1.0), ``rt_priority`` (10: the loop asks for SCHED_FIFO at this priority when the
    board keeps its own clock, i.e. not a free-running emulator; 0 or None: normal scheduling).
    """
    return BoardRig(address, config, limits, options)


@atexit.register
def _close_all() -> None:
    """On interpreter exit every open rig is stopped (a killed server leaves it to the board's watchdog)."""
    for rig in list(_OPEN):
        rig.close()
