"""The one interface a live session drives, whatever the rig behind it.

A *batch* holds rows, one per session; a row is a rig with its setup, its
state and its noise stream. The live server steps every running session
of a kind through one batch, and a hardware rig implements the same
interface for its one row. The contract:

``new(configs, rng)``
    A batch of ``len(configs)`` rows at rest at ``t = 0``; ``rng`` seeds each
    row's sensor noise. ``configs[i]`` is the sim config of row ``i``.
``configs``
    The config of each row, in row order.
``configure(i, config)``
    Row ``i`` takes a new setup now; its state (and time) carries on.
``reset(i)``
    Row ``i`` back at rest at ``t = 0``, controller state cleared.
``advance(n_steps, out=None) -> ndarray (rows, n_steps, len(columns))``
    Every row steps ``n_steps`` control periods; sample ``k`` of a row is its
    instruments at the period's start and its states at the end. A faulted
    row keeps returning its frozen last sample.
``faulted() -> bool ndarray (rows,)``
    Which rows stopped because their state stopped being finite (or, on
    hardware, because the board reported a fault).
``take(rows) -> batch``
    A new batch of those rows, in that order, each carrying its state on.
``joined(batches) -> batch``
    One batch holding every row of ``batches``, in order, states carried on.

Rows of one batch share a control period. Nothing outside the batch reads
or writes its arrays.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any, ClassVar, Protocol, Self

import numpy as np


class RigBatch(Protocol):
    configs: list[Any]

    @property
    def n_sessions(self) -> int: ...

    def configure(self, i: int, config: Any) -> None: ...

    def reset(self, i: int) -> None: ...

    def advance(self, n_steps: int, out: np.ndarray | None = None) -> np.ndarray: ...

    def faulted(self) -> np.ndarray: ...

    def take(self, rows: Sequence[int]) -> RigBatch: ...

    def joined(self, others: Sequence[RigBatch]) -> RigBatch: ...


class RowArrays:
    """``take`` and ``joined`` for a batch whose rows live in arrays of shape ``(rows, …)``.

    ``row_arrays`` names them; ``padded_arrays`` may differ in width between
    batches (a controller's memory) and are zero-padded when joined.
    """

    row_arrays: ClassVar[tuple[str, ...]] = ()
    padded_arrays: ClassVar[tuple[str, ...]] = ()
    configs: list[Any]

    def take(self, rows: Sequence[int]) -> Self:
        idx = np.asarray(rows, dtype=np.intp)
        new = copy.copy(self)
        for name in self.row_arrays:
            setattr(new, name, getattr(self, name)[idx].copy())
        new.configs = [self.configs[i] for i in rows]
        return new

    def joined(self, others: Sequence[Self]) -> Self:
        """This batch's rows, then every row of ``others``."""
        parts = [self, *others]
        new = copy.copy(self)
        for name in self.row_arrays:
            arrays = [getattr(b, name) for b in parts]
            if name in self.padded_arrays:
                width = max(a.shape[1] for a in arrays)
                arrays = [np.pad(a, ((0, 0), (0, width - a.shape[1]))) if a.shape[1] < width else a
                          for a in arrays]
            setattr(new, name, np.concatenate(arrays))
        new.configs = [c for b in parts for c in b.configs]
        return new
