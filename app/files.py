"""Files only the server's user may read: the data directory is 0700 and every file in it 0600.

Modes are set explicitly (``fchmod``/``chmod``), not left to ``os.open``'s
mode argument, which the process umask can only narrow and which an
existing file ignores; so the guarantee holds whatever the umask.
"""

from __future__ import annotations

import os
from pathlib import Path

DIR_MODE = 0o700
FILE_MODE = 0o600


def private_dir(path: Path, *, exist_ok: bool = True) -> Path:
    """Make ``path`` (and missing parents) and set its mode to 0700."""
    path.mkdir(mode=DIR_MODE, parents=True, exist_ok=exist_ok)
    os.chmod(path, DIR_MODE)
    return path


def open_private(path: Path, flags: int) -> int:
    """``os.open`` with ``O_CREAT``, the file 0600 whether new or not."""
    fd = os.open(path, flags | os.O_CREAT, FILE_MODE)
    try:
        os.fchmod(fd, FILE_MODE)
    except BaseException:
        os.close(fd)
        raise
    return fd


def touch_private(path: Path) -> None:
    os.close(open_private(path, os.O_WRONLY))


def write_private(path: Path, data: str | bytes) -> None:
    """Replace ``path``'s contents with ``data``; the file is 0600."""
    raw = data.encode() if isinstance(data, str) else data
    fd = open_private(path, os.O_WRONLY | os.O_TRUNC)
    with os.fdopen(fd, "wb") as fh:
        fh.write(raw)

