"""The disk the recordings go to: a free-space floor for new runs, and a
reserve that keeps the server answering when the disk fills anyway.

A full disk must cost the running rigs their run, not the server its
logins: SQLite (in the same data directory) needs a few pages to log a
student in. So the server holds a reserve file (``disk_reserve_bytes``,
allocated for real) and gives it up the moment a recording write meets a
full disk; while it is spent, no rig may start, and it is taken back once
there is room again (``free ≥ floor + reserve``). Before that, runs are
refused (507) while the free space is below ``disk_free_floor_bytes``.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

from ..errors import FULL_ERRNOS, InsufficientStorage, is_disk_full

__all__ = ["FULL_ERRNOS", "DiskGuard", "is_disk_full", "megabytes"]

log = logging.getLogger(__name__)

RESERVE_FILE = "disk-reserve"
def megabytes(n: float) -> str:
    """A size for a message: ``0.3 MB``, ``412 MB``, ``2.1 GB``."""
    if n >= 1e9:
        return f"{n / 1e9:.1f} GB"
    return f"{n / 1e6:.0f} MB" if n >= 1e8 else f"{n / 1e6:.1f} MB"


class DiskGuard:
    def __init__(self, data_dir: Path, floor_bytes: int, reserve_bytes: int):
        self.data_dir = data_dir
        self.floor_bytes = floor_bytes
        self.reserve_bytes = reserve_bytes
        self.reserve_path = data_dir / RESERVE_FILE
        #: True from a full disk until the reserve is back: no rig may start meanwhile.
        self.spent = False

    def free_bytes(self) -> int:
        st = os.statvfs(self.data_dir)
        return st.f_bavail * st.f_frsize

    def check_can_run(self) -> None:
        """Raise ``InsufficientStorage`` (507) unless there is room for a new run."""
        if self.spent:
            raise InsufficientStorage("The server's disk is full: recordings are kept, but no rig may start "
                                      "until space is freed. Tell your instructor.", field="action")
        free = self.free_bytes()
        if free < self.floor_bytes:
            raise InsufficientStorage(f"The server's disk is nearly full ({megabytes(free)} free, runs need "
                                      f"{megabytes(self.floor_bytes)}): no rig may start until space is freed. "
                                      f"Tell your instructor.", field="action")

    def take_reserve(self) -> bool:
        """Allocate the reserve if it is missing and there is room for it above the floor; True if held."""
        if not self.reserve_bytes:
            self.spent = False
            return True
        if self.reserve_path.exists() and self.reserve_path.stat().st_size >= self.reserve_bytes:
            self.spent = False
            return True
        if self.free_bytes() < self.floor_bytes + self.reserve_bytes:
            return False
        fd = os.open(self.reserve_path, os.O_WRONLY | os.O_CREAT, 0o600)
        try:
            os.posix_fallocate(fd, 0, self.reserve_bytes)  # real blocks, not a sparse file
        except OSError as exc:
            os.close(fd)
            self.reserve_path.unlink(missing_ok=True)
            log.warning("could not allocate the disk reserve (%s)", exc)
            return False
        os.close(fd)
        if self.spent:
            log.warning("the disk has room again; the reserve is back and rigs may run")
        self.spent = False
        return True

    def release_reserve(self) -> None:
        """The disk is full: give the reserve to the database and refuse runs until it is back."""
        if not self.spent:
            log.error("the disk under %s is full: running rigs stopped, runs refused until space is freed "
                      "(%s of reserve released for the database)", self.data_dir, megabytes(self.reserve_bytes))
        self.spent = True
        self.reserve_path.unlink(missing_ok=True)
