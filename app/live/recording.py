"""A session's recording on disk, written as it is made, while the student records.

Samples go to ``samples.f64`` — raw float64 rows of the recorded columns,
one per control period — with one ``write`` per scheduler tick, so a
server that dies (even by SIGKILL) loses only the tick in flight: what was
written is in the OS's page cache, and on restart the file is read back up
to its last whole row. A rig records only while asked (Record on the
bench), so the file holds **stretches** of the session's samples:
``stretches.jsonl`` says, for each, the sample index its first row has
(a row's index is its stretch's first index plus its place in it).
``header.json`` says what the columns are; ``events.jsonl`` logs every
setup change, run, stop, reset, fault and Record on/off with the sample
index it applies from. The CSV download and the graded windows read the
file; the live plots read the session's memory (:mod:`.history`).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import shutil
import threading
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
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
STRETCHES = "stretches.jsonl"
_CSV_CHUNK_ROWS = 20_000


@dataclass(frozen=True)
class Stretch:
    """Rows ``row..row+count-1`` of the file hold samples ``index..index+count-1``."""

    index: int
    row: int
    count: int


class Recording:
    """Append-only float64 rows of ``len(columns)`` values, in stretches of consecutive sample indices."""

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
        self._starts = self._load_stretches()

    def _load_stretches(self) -> list[tuple[int, int]]:
        """(first index, first row) of each stretch; a recording from before stretches is one, from 0."""
        path = self.directory / STRETCHES
        starts: list[tuple[int, int]] = []
        if path.exists():
            for line in path.read_bytes().splitlines():
                try:
                    item = orjson.loads(line)
                    starts.append((int(item["index"]), int(item["row"])))
                except (orjson.JSONDecodeError, KeyError, TypeError, ValueError):  # a line torn by a crash
                    continue
        elif self.count:
            starts.append((0, 0))
        # A stretch begun just before a crash, whose rows never came, holds nothing.
        return [(i, r) for i, r in starts if r < self.count] or starts[-1:]

    @property
    def stretches(self) -> list[Stretch]:
        ends = [r for _, r in self._starts[1:]] + [self.count]
        return [Stretch(i, r, end - r) for (i, r), end in zip(self._starts, ends) if end > r]

    @property
    def end_index(self) -> int:
        """One past the index of the last recorded sample (0 when nothing is recorded)."""
        if not self._starts:
            return 0
        index, row = self._starts[-1]
        return index + self.count - row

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

    def append(self, rows: np.ndarray, index: int | None = None) -> None:
        """Write whole rows (``(n, len(columns))`` float64), samples ``index..`` (None: the next after the
        last), at the end of the file, or none of them.

        A write the disk cannot take (ENOSPC, or only part of it) is cut back to
        the last whole row before the error is raised, so the file never holds
        a torn row that the next tick's rows would be misaligned behind.
        """
        if len(rows) == 0:
            return
        view = memoryview(np.ascontiguousarray(rows, dtype=np.float64).tobytes())
        fd = self._open()
        try:
            if index is not None and (not self._starts or index != self.end_index):
                self._begin_stretch(index)
            elif not self._starts:  # rows without an index (a benchmark, a test): one stretch from 0
                self._starts.append((0, 0))
            while view:
                written = os.write(fd, view)
                view = view[written:]
        except OSError as exc:
            with contextlib.suppress(OSError):
                os.ftruncate(fd, self.count * self.row_bytes)
            self.error = exc
            raise
        self.count += len(rows)

    def _begin_stretch(self, index: int) -> None:
        known = [] if (self.directory / STRETCHES).exists() else self._starts  # the implicit first one, said
        line = b"".join(orjson.dumps({"index": i, "row": r}) + b"\n" for i, r in [*known, (index, self.count)])
        fd = open_private(self.directory / STRETCHES, os.O_WRONLY | os.O_APPEND)
        try:
            if os.write(fd, line) != len(line):
                raise OSError(28, "short write")
        finally:
            os.close(fd)
        self._starts.append((index, self.count))

    @property
    def nbytes(self) -> int:
        """Bytes of samples on disk."""
        return self.count * self.row_bytes

    def pieces(self, start: int, stop: int) -> list[Stretch]:
        """The recorded samples of indices ``start..stop-1``, as the parts of stretches that hold them."""
        out = []
        for s in self.stretches:
            lo, hi = max(start, s.index), min(stop, s.index + s.count)
            if hi > lo:
                out.append(Stretch(lo, s.row + lo - s.index, hi - lo))
        return out

    def covers(self, start: int, stop: int) -> bool:
        """Every sample ``start..stop-1`` is recorded."""
        return sum(p.count for p in self.pieces(start, stop)) == stop - start

    def read(self, start: int, stop: int) -> np.ndarray:
        """The recorded rows of samples ``start..stop-1``, in order (fewer where it did not record)."""
        parts = [self.read_rows(p.row, p.row + p.count) for p in self.pieces(start, stop)]
        if not parts:
            return np.empty((0, len(self.columns)))
        return parts[0] if len(parts) == 1 else np.concatenate(parts)

    def read_rows(self, start: int, stop: int) -> np.ndarray:
        """Rows ``start..stop-1`` of the file (fewer if the file is shorter)."""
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

    def last_index(self) -> int:
        """The sample index of the newest event (0: none), which the session's count must not fall behind."""
        events = self.events()
        return int(events[-1].get("index", 0)) if events else 0

    def was_recording(self) -> bool:
        """Record was on when the session was last saved (its newest ``record`` event says so)."""
        flags = [e.get("on") for e in self.events() if e.get("event") == "record"]
        return bool(flags[-1]) if flags else False

    def header(self) -> dict[str, Any]:
        return self.header_of(self.directory)

    @staticmethod
    def header_of(directory: Path) -> dict[str, Any]:
        path = directory / HEADER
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


@dataclass(frozen=True)
class CsvView:
    """What of a recording a CSV holds: samples ``start..stop-1`` (those recorded), these columns, and
    the rows whose ``t`` is within ``t_from_s..t_to_s`` (None: no bound); ``t`` rounded to ``t_decimals``."""

    start: int
    stop: int
    columns: tuple[str, ...]
    t_decimals: int | None = None
    t_from_s: float | None = None
    t_to_s: float | None = None


def csv_lines(recording: Recording, preamble: list[str], units: dict[str, str], view: CsvView,
              segment_starts: Sequence[int] = (0,)) -> Iterator[bytes]:
    """The recording's samples of ``view`` as CSV: the ``#`` preamble lines (written whole), a header row of
    ``name [unit]``, then ``index,segment,`` and the row's values (``segment_starts``: the first index of each
    segment, increasing).

    Runs on a worker thread, so it reads through a file of its own: the
    session's descriptor belongs to the event loop, which may close it.
    """
    head = "".join(f"{line}\n" for line in preamble)
    names = ["index", "segment"] + [f"{c} [{units[c]}]" if units.get(c) else c for c in view.columns]
    yield (head + ",".join(names) + "\n").encode()
    width = len(recording.columns)
    pick = np.array([recording.columns.index(c) for c in view.columns], dtype=np.intp)
    t_col = recording.columns.index("t") if "t" in recording.columns else None
    t_out = view.columns.index("t") if "t" in view.columns else None
    starts = np.asarray(segment_starts, dtype=np.int64)
    with open(recording.path, "rb") as fh:
        for piece in recording.pieces(view.start, view.stop):
            for offset in range(0, piece.count, _CSV_CHUNK_ROWS):
                n = min(piece.count - offset, _CSV_CHUNK_ROWS)
                row = piece.row + offset
                data = os.pread(fh.fileno(), n * recording.row_bytes, row * recording.row_bytes)
                rows = np.frombuffer(data[: len(data) - len(data) % recording.row_bytes], dtype=np.float64)
                rows = rows.reshape(-1, width)
                if not len(rows):
                    return
                index = np.arange(piece.index + offset, piece.index + offset + len(rows))
                if t_col is not None and (view.t_from_s is not None or view.t_to_s is not None):
                    # Compared as the CSV shows it: the sample at 0.20000000000000004 s is the one at 0.2 s.
                    t = rows[:, t_col] if view.t_decimals is None else np.round(rows[:, t_col], view.t_decimals)
                    keep = np.ones(len(rows), dtype=bool)
                    if view.t_from_s is not None:
                        keep &= t >= view.t_from_s
                    if view.t_to_s is not None:
                        keep &= t <= view.t_to_s
                    rows, index = rows[keep], index[keep]
                    if not len(rows):
                        continue
                out = np.ascontiguousarray(rows[:, pick])
                if t_out is not None and view.t_decimals is not None:
                    # t is k·dt summed in floats (0.009000000000000001): the sample period's digits are all it has.
                    out[:, t_out] = np.round(out[:, t_out], view.t_decimals)
                # orjson writes each float in its shortest exact form, far faster than %-formatting.
                body = orjson.dumps(out, option=orjson.OPT_SERIALIZE_NUMPY)[2:-2].replace(b"null", b"nan")
                lines = body.split(b"],[")
                segs = np.searchsorted(starts, index, side="right") - 1
                yield b"".join(b"%d,%d,%s\n" % (i, seg, line) for i, seg, line in zip(index.tolist(), segs, lines))
