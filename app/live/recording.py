"""A session's recording on disk, written as it is made.

Samples go to ``samples.f64`` — raw float64 rows, one per control period —
with one ``write`` per scheduler tick, so a server that dies (even by
SIGKILL) loses only the tick in flight: what was written is in the OS's
page cache, and on restart the file is read back up to its last whole row.
``header.json`` says what the columns are; ``events.jsonl`` logs every
setup change, run, stop, reset and fault with the sample index it applies
from. Streams and the CSV download read the same file, so they can never
disagree with the recording.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import shutil
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import orjson

from ..files import (
    open_private,
    private_dir,
    touch_private,
    write_private,
)

log = logging.getLogger(__name__)

SAMPLES = "samples.f64"
HEADER = "header.json"
EVENTS = "events.jsonl"
_CSV_CHUNK_ROWS = 20_000


class Recording:
    """Append-only float64 rows of ``len(columns)`` values."""

    def __init__(self, directory: Path, columns: tuple[str, ...]):
        self.directory = directory
        self.columns = columns
        self.row_bytes = 8 * len(columns)
        self.path = directory / SAMPLES
        self._fd: int | None = None
        # The engine thread appends while the loop reads: one descriptor, opened once.
        self._fd_lock = threading.Lock()
        self._deleted = False
        #: The error of the last append that could not be written (a full disk); the manager clears it.
        self.error: OSError | None = None
        size = self.path.stat().st_size if self.path.exists() else 0
        self.count = size // self.row_bytes
        if size % self.row_bytes:
            # A row torn by a crash mid-write: keep only whole rows.
            os.truncate(self.path, self.count * self.row_bytes)

    @classmethod
    def create(cls, directory: Path, columns: tuple[str, ...], header: dict[str, Any]) -> Recording:
        private_dir(directory, exist_ok=False)  # 0700, its files 0600, whatever the umask
        write_private(directory / HEADER, json.dumps({**header, "columns": list(columns)}, indent=2))
        touch_private(directory / SAMPLES)
        return cls(directory, columns)

    def _open(self) -> int:
        with self._fd_lock:
            if self._fd is None:
                if self._deleted:  # a read racing the delete must not bring the directory back
                    raise FileNotFoundError(f"recording {self.directory.name} was deleted")
                private_dir(self.directory)
                self._fd = open_private(self.path, os.O_RDWR | os.O_APPEND)
            return self._fd

    def append(self, rows: np.ndarray) -> None:
        """Write whole rows (``(n, len(columns))`` float64) at the end of the file, or none of them.

        A write the disk cannot take (ENOSPC, or only part of it) is cut back to
        the last whole row before the error is raised, so the file never holds
        a torn row that the next tick's rows would be misaligned behind.
        """
        if len(rows) == 0:
            return
        view = memoryview(np.ascontiguousarray(rows, dtype=np.float64).tobytes())
        fd = self._open()
        try:
            while view:
                written = os.write(fd, view)
                view = view[written:]
        except OSError as exc:
            with contextlib.suppress(OSError):
                os.ftruncate(fd, self.count * self.row_bytes)
            self.error = exc
            raise
        self.count += len(rows)

    @property
    def nbytes(self) -> int:
        """Bytes of samples on disk."""
        return self.count * self.row_bytes

    def read(self, start: int, stop: int) -> np.ndarray:
        """Rows ``start..stop-1`` (fewer if the file is shorter)."""
        stop = min(stop, self.count)
        if stop <= start:
            return np.empty((0, len(self.columns)))
        data = os.pread(self._open(), (stop - start) * self.row_bytes, start * self.row_bytes)
        return np.frombuffer(data, dtype=np.float64).reshape(-1, len(self.columns))

    def log(self, event: dict[str, Any]) -> bool:
        """Append one event line; False if the disk could not take it (the rest goes on without it)."""
        line = orjson.dumps(event) + b"\n"
        try:
            fd = open_private(self.directory / EVENTS, os.O_WRONLY | os.O_APPEND)
        except OSError as exc:
            log.warning("event %s of %s not logged: %s", event.get("event"), self.directory.name, exc)
            return False
        try:
            end = os.fstat(fd).st_size
            try:
                if os.write(fd, line) != len(line):
                    raise OSError(28, "short write")
            except OSError as exc:
                with contextlib.suppress(OSError):
                    os.ftruncate(fd, end)  # no torn line
                log.warning("event %s of %s not logged: %s", event.get("event"), self.directory.name, exc)
                return False
        finally:
            os.close(fd)
        return True

    def events(self) -> list[dict[str, Any]]:
        path = self.directory / EVENTS
        if not path.exists():
            return []
        out = []
        for line in path.read_bytes().splitlines():
            try:
                out.append(orjson.loads(line))
            except orjson.JSONDecodeError:  # a line torn by a crash
                continue
        return out

    def header(self) -> dict[str, Any]:
        path = self.directory / HEADER
        return json.loads(path.read_text()) if path.exists() else {}

    def sync(self) -> None:
        if self._fd is not None:
            try:
                os.fsync(self._fd)
            except OSError as exc:  # a full or failing disk: the manager learns of it from the next append
                log.warning("fsync of %s failed: %s", self.directory.name, exc)

    def close(self) -> None:
        with self._fd_lock:
            if self._fd is not None:
                os.close(self._fd)
                self._fd = None

    def delete(self) -> None:
        """Remove the files (call :meth:`close` first, on the thread that reads)."""
        self._deleted = True
        self.close()
        shutil.rmtree(self.directory, ignore_errors=True)


def csv_lines(recording: Recording, preamble: list[str], units: dict[str, str], stop: int,
              segment_starts: Sequence[int] = (0,)) -> Iterator[bytes]:
    """The recording up to row ``stop`` as CSV: the ``#`` preamble lines (written whole), a header
    row of ``name [unit]``, then ``index,segment,`` and the row's values
    (``segment_starts``: the first index of each segment, increasing).

    Runs on a worker thread, so it reads through a file of its own: the
    session's descriptor belongs to the event loop, which may close it.
    """
    head = "".join(f"{line}\n" for line in preamble)
    names = ["index", "segment"] + [f"{c} [{units[c]}]" if units.get(c) else c for c in recording.columns]
    yield (head + ",".join(names) + "\n").encode()
    width = len(recording.columns)
    starts = np.asarray(segment_starts, dtype=np.int64)
    with open(recording.path, "rb") as fh:
        for start in range(0, stop, _CSV_CHUNK_ROWS):
            n = min(stop, start + _CSV_CHUNK_ROWS) - start
            data = os.pread(fh.fileno(), n * recording.row_bytes, start * recording.row_bytes)
            rows = np.frombuffer(data[: len(data) - len(data) % recording.row_bytes], dtype=np.float64)
            rows = rows.reshape(-1, width)
            if not len(rows):
                break
            # orjson writes each float in its shortest exact form, far faster than %-formatting.
            body = orjson.dumps(rows, option=orjson.OPT_SERIALIZE_NUMPY)[2:-2].replace(b"null", b"nan")
            lines = body.split(b"],[")
            segs = np.searchsorted(starts, np.arange(start, start + len(lines)), side="right") - 1
            yield b"".join(b"%d,%d,%s\n" % (start + i, seg, line) for i, (seg, line) in enumerate(zip(segs, lines)))
