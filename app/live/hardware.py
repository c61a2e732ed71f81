"""A live session on a registered hardware rig: which rig and booking it holds, and the board link.

The board is one more backend of sim's batch interface (``hardware.connect``
gives a one-row :class:`sim.batch.RigBatch`), so the scheduler, streams and
recordings drive it as they drive the simulator. What differs is kept here:
a hardware session holds its board only while it runs (a stopped session
leaves the serial port, and so the rig, free), its run needs the booking of
the slot that is on now, and its link's health (jitter, missed deadlines,
faults) is read from the board and shown with the run.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from ..errors import AppError

log = logging.getLogger(__name__)


class RigUnreachable(AppError):
    """The board of a registered rig did not answer (or refused the handshake)."""

    status = 503
    code = "rig_unreachable"


@dataclass(frozen=True)
class HardwareBinding:
    """The registered rig a session runs on and, while it may run, the booking that lets it."""

    rig_id: int
    rig_name: str
    address: str
    booking_id: int | None = None
    booking_ends_at: datetime | None = None
    #: The instructor removed the rig: the session keeps its recording, but runs no more and is stored
    #: without it (the database already dropped the reference).
    removed: bool = False


def unmeasured_columns() -> tuple[str, ...]:
    """The columns a board cannot measure (NaN in its rows and CSV), as the hardware layer declares them."""
    from hardware.realtime import UNMEASURED
    return UNMEASURED


def open_board(binding: HardwareBinding, config: Any, link_timeout_s: float | None = None) -> Any:
    """Connect to the rig's board and configure it (blocking: call it on a thread)."""
    import hardware  # the hardware layer (pyserial); the app is the only part that uses it

    options: dict[str, Any] = {}
    if link_timeout_s is not None:
        options = {"link_timeout_s": link_timeout_s, "watchdog_ms": max(1, round(1e3 * link_timeout_s))}
    try:
        return hardware.connect(binding.address, config, None, **options)
    except Exception as exc:  # the hardware layer's errors (serial, handshake, version) all land here
        log.warning("rig %s (%s) could not be opened: %s", binding.rig_name, binding.address, exc)
        # Students never see a board's address (the log keeps it for the operator).
        said = str(exc).replace(binding.address, "its port")
        raise RigUnreachable(f"The rig {binding.rig_name} could not be opened: {said}. It was not started; try "
                             f"again, or tell your instructor.", field="hardware") from exc


def _get(status: Any, *names: str) -> Any:
    for name in names:
        if isinstance(status, dict) and name in status:
            return status[name]
        if hasattr(status, name):
            return getattr(status, name)
    return None


def link_of(board: Any) -> dict[str, Any] | None:
    """The board's ``status()`` as the API shows it: state, fault, jitter p50/p99 (s), missed deadlines."""
    try:
        status = board.status()
    except Exception:  # a link that broke mid-read says so through faulted(); the figures wait
        log.exception("reading a board's status failed")
        return None
    state = _get(status, "link", "state", "link_state")
    # The loop's timing is the status's ``timing`` (hardware.LoopTiming), or the status itself.
    timing = _get(status, "timing") or status
    p50 = _get(timing, "jitter_p50_s")
    p99 = _get(timing, "jitter_p99_s")
    fault = _get(status, "fault", "last_fault", "fault_message")
    address = getattr(board, "address", None)
    if fault and isinstance(address, str) and address:
        fault = str(fault).replace(address, "its port")  # shown to the student, who never sees the address
    return {"state": str(state) if state is not None else "unknown",
            "fault": str(fault) if fault else None,
            "jitter_p50_s": _finite(p50),
            "jitter_p99_s": _finite(p99),
            "missed_deadlines": int(_get(timing, "missed_deadlines", "missed") or 0),
            "lost_frames": int(_get(timing, "lost_frames") or 0),
            "clamps": int(_get(status, "clamps") or 0)}


def _finite(value: Any) -> float | None:
    """A figure the board has measured, or None (not yet: NaN before its first samples)."""
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def link_summary(link: dict[str, Any] | None) -> str:
    """One line for the CSV preamble and the page: "loop jitter p50 0.012 ms, p99 0.180 ms; 0 missed deadlines"."""
    if not link:
        return "no link figures"
    def ms(v: float | None) -> str:
        return f"{1e3 * v:.3f} ms" if v is not None else "?"
    extra = "".join(f", {link[k]} {words}" for k, words in (("lost_frames", "lost frames"),
                                                              ("clamps", "commands clamped to the limits"))
                    if link.get(k))
    return (f"loop jitter p50 {ms(link.get('jitter_p50_s'))}, p99 {ms(link.get('jitter_p99_s'))}; "
            f"{link.get('missed_deadlines', 0)} missed deadlines{extra}")


def close_board(board: Any, *, estop: bool = False) -> None:
    """Stop the rig and let its port go (blocking). An e-stop first when asked; closing alone stops the
    motor and releases the brake (the board's safe state), and a board no longer there is already safe."""
    try:
        if estop:
            board.estop()
    except Exception:
        log.exception("e-stop of a board failed")
    try:
        board.close()
    except Exception:
        log.exception("closing a board failed")
