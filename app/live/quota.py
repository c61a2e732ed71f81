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
