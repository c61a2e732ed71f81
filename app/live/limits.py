"""Whether a user may start one more rig now: their share, the server's, their storage quota and the disk."""

from __future__ import annotations

from ..errors import LimitReached
from ..models import User
from ..settings import Settings
from .disk import DiskGuard
from .quota import StorageQuota
from .scheduler import Scheduler
from .session import LiveSession


class RunLimits:
    def __init__(self, settings: Settings, sessions: dict[str, LiveSession], scheduler: Scheduler,
                 quota: StorageQuota, disk: DiskGuard):
        self.settings = settings
        self.sessions = sessions
        self.scheduler = scheduler
        self.quota = quota
        self.disk = disk

    def running_of(self, owner_id: int) -> list[LiveSession]:
        return [s for s in self.sessions.values() if s.owner_id == owner_id and s.status == "running"]

    def check(self, user: User) -> None:
        """A 409 (:class:`LimitReached`) or a 507 if ``user`` may not start a rig now."""
        instructor = user.role == "instructor"
        limit = self.settings.max_live_per_instructor if instructor else self.settings.max_live_per_student
        running = self.running_of(user.id)
        if len(running) >= limit:
            names = ", ".join(s.name or s.id for s in running[:5]) + (", …" if len(running) > 5 else "")
            raise LimitReached(f"You already have {len(running)} rigs running ({names}); "
                               f"{'an instructor' if instructor else 'a student'} may run {limit} at once. "
                               f"Stop one first.", field="action")
        if self.scheduler.running >= self.settings.max_live_total:
            raise LimitReached("The server is running as many rigs as it can; try again later.", field="action")
        self.quota.check_can_run(user, self.sessions.values())
        self.disk.check_can_run()
