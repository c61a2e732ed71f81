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

import json
import os
import shutil
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import orjson

from ..files import (
    append_private,
    open_private,
    private_dir,
    touch_private,
    write_private,
)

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
                private_dir(self.directory)
                self._fd = open_private(self.path, os.O_RDWR | os.O_APPEND)
            return self._fd

    def append(self, rows: np.ndarray) -> None:
        """Write whole rows (``(n, len(columns))`` float64) at the end of the file."""
        if len(rows) == 0:
            return
        view = memoryview(np.ascontiguousarray(rows, dtype=np.float64)).cast("B")
        fd = self._open()
        while view:
            written = os.write(fd, view)
            view = view[written:]
        self.count += len(rows)

    def read(self, start: int, stop: int) -> np.ndarray:
        """Rows ``start..stop-1`` (fewer if the file is shorter)."""
        stop = min(stop, self.count)
        if stop <= start:
            return np.empty((0, len(self.columns)))
        data = os.pread(self._open(), (stop - start) * self.row_bytes, start * self.row_bytes)
        return np.frombuffer(data, dtype=np.float64).reshape(-1, len(self.columns))

    def log(self, event: dict[str, Any]) -> None:
        append_private(self.directory / EVENTS, orjson.dumps(event) + b"\n")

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
            os.fsync(self._fd)

    def close(self) -> None:
        with self._fd_lock:
            if self._fd is not None:
                os.close(self._fd)
                self._fd = None

    def delete(self) -> None:
        """Remove the files (call :meth:`close` first, on the thread that reads)."""
        self.close()
        shutil.rmtree(self.directory, ignore_errors=True)


def csv_lines(recording: Recording, preamble: list[str], units: dict[str, str], stop: int) -> Iterator[bytes]:
    """The recording up to row ``stop`` as CSV: ``#`` preamble lines, a header
    row of ``name [unit]``, then ``index,`` and the row's values.

    Runs on a worker thread, so it reads through a file of its own: the
    session's descriptor belongs to the event loop, which may close it.
    """
    head = "".join(f"# {line}\n" for line in preamble)
    names = ["index"] + [f"{c} [{units[c]}]" if units.get(c) else c for c in recording.columns]
    yield (head + ",".join(names) + "\n").encode()
    width = len(recording.columns)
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
            yield b"".join(b"%d,%s\n" % (start + i, line) for i, line in enumerate(lines))
