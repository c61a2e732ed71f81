"""A session's controller as two rows of floats, parameters and state, so one
compiled kernel steps sessions that run different laws side by side.

Each law claims its own slots where it is written (``PID = PARAMETERS.claim(
"pid", PIDParams)``) and packs them itself; the slots are a named tuple of
indices the kernels read by the field's own name (``c[PID.kp]``): numba
freezes a module's tuples as constants, so a slot costs what a literal
index costs. What every law shares lives here: which law and loop a row
runs, the controller's nominal plant model, and whether it has started.
"""

from __future__ import annotations

from collections import namedtuple
from collections.abc import Iterable, Mapping
from dataclasses import fields, is_dataclass
from typing import Any

import numpy as np

KINDS = ("open_loop", "pid", "afc", "rc", "acfc", "spalc", "smc")
K_OPEN, K_PID, K_AFC, K_RC, K_ACFC, K_SPALC, K_SMC = range(len(KINDS))

LOOPS = ("velocity", "position")
LOOP_VELOCITY, LOOP_POSITION = range(2)


class Row:
    """One row's slots, handed out in the order the laws' modules load (the same in every process)."""

    def __init__(self, what: str):
        self.what = what
        self.size = 0
        self.owners: dict[str, range] = {}

    def claim(self, owner: str, names: type | Iterable[str]) -> Any:
        """Slots for ``names`` (or every field of a parameter dataclass), as a named tuple of indices."""
        names = tuple(f.name for f in fields(names)) if is_dataclass(names) else tuple(names)  # type: ignore[arg-type]
        if owner in self.owners:
            raise ValueError(f"{owner} already claimed {self.what} slots")
        start, self.size = self.size, self.size + len(names)
        self.owners[owner] = range(start, self.size)
        return namedtuple(owner, names)(*range(start, self.size))

    def zeros(self, n: int | None = None) -> np.ndarray:
        return np.zeros(self.size if n is None else (n, self.size))


PARAMETERS = Row("parameter")
STATE = Row("state")

#: Every row: the law and the loop it closes, and the plant model m = τ̂/K̂ (s·V/(rad/s)) and K̂
#: ((rad/s)/V) that ACFC and SPALC need.
COMMON = PARAMETERS.claim("common", ("kind", "loop", "plant_m", "plant_k"))
#: Set once a law has run a period: its first period seeds its filters from the measurement.
STARTED = STATE.claim("started", ("started",)).started


def pack_fields(row: np.ndarray, slots: Any, params: Any, encoded: Mapping[str, float] | None = None) -> None:
    """Each slot gets the field of its name, as a float, unless ``encoded`` gives it (a choice's index)."""
    encoded = encoded or {}
    for name, i in slots._asdict().items():
        row[i] = encoded[name] if name in encoded else float(getattr(params, name))
