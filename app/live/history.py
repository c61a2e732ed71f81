"""A session's recent samples in memory: what its plots and streams read.

The rig streams whether or not it records to disk, so the stream cannot
read the recording file; it reads this instead. It holds the newest
``max_samples`` rows (every column), as the chunks the ticks brought, and
forgets older ones: a client asking for an index it no longer holds gets
the oldest it has, and the stream frame says how many it skipped. Touched
only on the event loop (the ticks publish there), so it needs no lock.
"""

from __future__ import annotations

from collections import deque

import numpy as np


class History:
    """The newest rows by sample index; indices never restart."""

    def __init__(self, width: int, max_samples: int, end: int = 0):
        self.width = width
        self.max_samples = max(1, max_samples)
        #: One past the newest index held (the session's published samples).
        self.end = end
        self._chunks: deque[tuple[int, np.ndarray]] = deque()
        self._held = 0

    @property
    def start(self) -> int:
        """The oldest index held (``end`` when empty)."""
        return self._chunks[0][0] if self._chunks else self.end

    def append(self, start: int, rows: np.ndarray) -> None:
        """Rows ``start..`` (``start`` ≥ ``end``: a gap, after a restart, empties what came before)."""
        if not len(rows):
            return
        if start != self.end:
            self._chunks.clear()
            self._held = 0
        # A copy: a tick's rows are a view of the whole group's array, which a stopped session would keep.
        self._chunks.append((start, np.array(rows, dtype=np.float64)))
        self._held += len(rows)
        self.end = start + len(rows)
        while self._held - len(self._chunks[0][1]) >= self.max_samples:
            self._held -= len(self._chunks.popleft()[1])

    def read(self, start: int, stop: int) -> np.ndarray:
        """Rows ``max(start, self.start)..stop-1`` (fewer if it holds fewer)."""
        start, stop = max(start, self.start), min(stop, self.end)
        if stop <= start:
            return np.empty((0, self.width))
        parts = []
        for first, rows in reversed(self._chunks):  # from the newest: a live stream reads the last few
            if first + len(rows) <= start:
                break
            if first < stop:
                parts.append(rows[max(0, start - first): stop - first])
        return parts[0] if len(parts) == 1 else np.concatenate(parts[::-1])
