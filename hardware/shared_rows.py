"""The rows and status a real-time loop hands to its BoardRig: one shared-memory block, one writer.

Layout, float64 throughout: ``[0]`` the number of rows ever written, then the
status slots (:data:`STATUS_FIELDS`), two timing histograms (:data:`HIST_BINS`
bins of 1 µs, the last one "longer": jitter and latency, counted by the loop,
read into percentiles by the BoardRig so the loop never sorts), then a ring of
``capacity`` rows of ``width`` columns. The writer fills a row, then bumps the count; the reader
reads the count, then the rows below it (an aligned 8-byte store is atomic on
the hosts we run on). A reader that falls more than ``capacity`` rows behind
loses the oldest and is told how many.
"""

from __future__ import annotations

from multiprocessing import shared_memory

import numpy as np

STATUS_FIELDS = (
    "state", "samples", "lost_frames", "reordered_frames", "crc_errors", "bad_frames", "garbage_bytes",
    "missed_deadlines", "clamps",
    "free_running", "link_rtt_s", "reconnects", "brake_temperature_c", "period_s", "run_samples",
)
STATES = ("connecting", "running", "faulted", "closed")
HIST_BINS = 20_001
HIST_BIN_S = 1e-6
_HEAD = 1 + len(STATUS_FIELDS) + 2 * HIST_BINS


class SharedRows:
    def __init__(self, capacity: int, width: int, name: str | None = None):
        size = 8 * (_HEAD + capacity * width)
        self._shm = shared_memory.SharedMemory(name=name, create=name is None, size=size if name is None else 0)
        self.owner = name is None
        self.name = self._shm.name
        self.capacity, self.width = capacity, width
        flat = np.ndarray((_HEAD + capacity * width,), dtype=np.float64, buffer=self._shm.buf)
        if self.owner:
            flat[:] = 0.0
        self._count = flat[0:1]
        n_status = len(STATUS_FIELDS)
        self.status = flat[1:1 + n_status]
        self.jitter = flat[1 + n_status:1 + n_status + HIST_BINS]
        self.latency = flat[1 + n_status + HIST_BINS:_HEAD]
        self.rows = flat[_HEAD:].reshape(capacity, width)
        self.read_count = 0

    # ---- writer ----

    def append(self, row: np.ndarray) -> None:
        n = int(self._count[0])
        self.rows[n % self.capacity] = row
        self._count[0] = n + 1

    def count(self, hist: np.ndarray, value_s: float) -> None:
        i = int(value_s / HIST_BIN_S)
        hist[i if i < HIST_BINS else HIST_BINS - 1] += 1.0

    def clear_histograms(self) -> None:
        self.jitter[:] = 0.0
        self.latency[:] = 0.0

    def set(self, field: str, value: float) -> None:
        self.status[STATUS_FIELDS.index(field)] = value

    # ---- reader ----

    def written(self) -> int:
        return int(self._count[0])

    def take(self) -> tuple[np.ndarray, int]:
        """The rows written since the last take, oldest first, and how many were lost to the ring wrapping."""
        end = int(self._count[0])
        start = self.read_count
        lost = 0
        if end - start > self.capacity:
            lost = end - start - self.capacity
            start = end - self.capacity
        idx = np.arange(start, end) % self.capacity
        out = self.rows[idx].copy()
        self.read_count = end
        return out, lost

    @staticmethod
    def percentile(hist: np.ndarray, q: float) -> float:
        """The ``q`` % point of a histogram (s, bin centre); NaN when empty."""
        cumulative = np.cumsum(hist)
        if cumulative[-1] == 0:
            return float("nan")
        return (int(np.searchsorted(cumulative, q / 100.0 * cumulative[-1])) + 0.5) * HIST_BIN_S

    def get(self, field: str) -> float:
        return float(self.status[STATUS_FIELDS.index(field)])

    def close(self) -> None:
        # Drop the numpy views first: SharedMemory refuses to close while buffers are exported.
        del self._count, self.status, self.rows, self.jitter, self.latency
        self._shm.close()
        if self.owner:
            try:
                self._shm.unlink()
            except FileNotFoundError:
                pass
