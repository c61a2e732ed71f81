"""Why a running rig stops on its own: each rule reads a tick's results or the clock and names the
sessions to stop, with the sentence the student reads; the runner stops them."""

from __future__ import annotations

from collections.abc import Iterable

from .disk import is_disk_full
from .quota import StorageQuota
from .scheduler import Group, StepResult
from .session import LiveSession, Status

#: A session to stop: (session, status, message, event).
Halt = tuple[LiveSession, Status, str, str]


def after_tick(results: list[StepResult], limit_s: float) -> tuple[list[Halt], bool]:
    """Publish each member's new rows; the sessions to stop (a write error, a fault, the recording's length
    limit), and whether a recording met a full disk."""
    halts: list[Halt] = []
    disk_full = False
    for res in results:
        group = res.group
        for session, rows, bad in zip(group.members, res.rows, res.bad):
            error, session.recording.error = session.recording.error, None
            if error is not None and is_disk_full(error):
                disk_full = True
            elif error is not None:  # not the disk's room but the disk itself: this rig only
                t = session.t_s or 0.0
                halts.append((session, "stopped", f"Stopped: the server could not write your recording "
                                                  f"({error.strerror}); it is kept up to t = {t:.3f} s.",
                              "write_error"))
                continue
            session.publish(session.samples, rows, res.last_due_s(len(rows)))
            if bad:
                halts.append((session, "faulted", session.backend.fault(session, rows), "fault"))
            elif session.samples * group.dt >= limit_s:
                halts.append((session, "stopped", f"Stopped: the rig has run {limit_s:g} s in this session, the "
                                                  f"most one session runs; what it recorded is kept.", "limit"))
    return halts, disk_full


def disk_full(groups: Iterable[Group]) -> list[Halt]:
    """A recording met a full disk: every running rig records on it, so all stop."""
    return [(s, "stopped", f"Stopped: the server's disk is full; your recording is kept up to t = "
                           f"{s.t_s or 0.0:.3f} s.", "disk_full")
            for group in groups for s in group.members]


def idle(sessions: Iterable[LiveSession], now_mono: float, idle_s: float) -> list[Halt]:
    return [(s, "stopped", f"Stopped after {idle_s:g} s with nobody watching or changing it; the recording is "
                           f"kept.", "idle")
            for s in sessions if s.status == "running" and s.subscribers == 0 and now_mono - s.last_activity > idle_s]


def over_quota(quota: StorageQuota, sessions: Iterable[LiveSession]) -> list[Halt]:
    return [(s, "stopped", quota.stop_message(), "quota") for s in quota.over(sessions)]
