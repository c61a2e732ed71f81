"""The storage quota of a student: the samples all their sessions keep on disk.

Checked when a rig is asked to run (507 ``quota``) and once a second for the
running rigs, which stop with a message once their owner reaches it; so a
recording may pass the quota by at most about a second of samples.
Instructors have none.
"""

from __future__ import annotations

from collections.abc import Iterable

from ..errors import InsufficientStorage
from ..models import User
from .disk import megabytes
from .session import LiveSession


def stored_bytes(sessions: Iterable[LiveSession], owner_id: int) -> int:
    """Bytes of recorded samples the owner's sessions keep on disk."""
    return sum(s.recording.nbytes for s in sessions if s.owner_id == owner_id)


def storage_rate(sessions: Iterable[LiveSession], owner_id: int, quota_bytes: int | None) -> dict[str, float | None]:
    """How fast the owner's running, recording sessions fill the disk (bytes/s: each one's row at its sample
    period, in real time), and the minutes of it the quota has left (None: nothing records, or no quota)."""
    sessions = list(sessions)
    rate = sum(s.recording_bytes_per_s for s in sessions
               if s.owner_id == owner_id and s.recording_on and s.status == "running")
    left = None
    if quota_bytes is not None and rate > 0:
        left = max(0.0, quota_bytes - stored_bytes(sessions, owner_id)) / rate / 60
    return {"recording_bytes_per_s": rate, "minutes_left": left}


class StorageQuota:
    def __init__(self, quota_bytes: int):
        self.quota_bytes = quota_bytes
        #: Owners whose rigs count against it (students), learnt when they run one.
        self._students: set[int] = set()

    def of(self, user: User) -> int | None:
        """``user``'s quota in bytes, ``None`` for none."""
        return self.quota_bytes if self.quota_bytes and user.role == "student" else None

    def check_can_run(self, user: User, sessions: Iterable[LiveSession]) -> None:
        quota = self.of(user)
        if quota is None:
            return
        self._students.add(user.id)
        used = stored_bytes(sessions, user.id)
        if used >= quota:
            raise InsufficientStorage(f"Your recordings use {megabytes(used)}, your storage quota is "
                                      f"{megabytes(quota)}; delete sessions you no longer need to make room.",
                                      field="action", code="quota")

    def over(self, sessions: Iterable[LiveSession]) -> list[LiveSession]:
        """The running sessions whose owners have reached the quota (one pass over every session)."""
        if not self.quota_bytes:
            return []
        sessions = list(sessions)
        running = [s for s in sessions if s.status == "running" and s.owner_id in self._students]
        if not running:
            return []
        used = dict.fromkeys({s.owner_id for s in running}, 0)
        for s in sessions:
            if s.owner_id in used:
                used[s.owner_id] += s.recording.nbytes
        return [s for s in running if used[s.owner_id] >= self.quota_bytes]

    def stop_message(self) -> str:
        return (f"Stopped: your recordings reached your storage quota of {megabytes(self.quota_bytes)}; they are "
                f"kept. Delete sessions you no longer need to make room.")
