"""Named, unit-carrying results of a run."""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class Trace:
    """Columns of equal length by name; ``trace["velocity"]`` is an array."""

    columns: dict[str, np.ndarray]
    units: dict[str, str] = field(default_factory=dict)

    @classmethod
    def from_array(cls, names: tuple[str, ...], data: np.ndarray, units: dict[str, str] | None = None) -> Trace:
        return cls({name: data[:, j].copy() for j, name in enumerate(names)}, dict(units or {}))

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __contains__(self, name: str) -> bool:
        return name in self.columns

    def __len__(self) -> int:
        return len(next(iter(self.columns.values())))

    @property
    def names(self) -> list[str]:
        return list(self.columns)

    def with_columns(self, extra: dict[str, np.ndarray], units: dict[str, str] | None = None) -> Trace:
        return Trace({**self.columns, **extra}, {**self.units, **(units or {})})

    def select(self, names: list[str], rename: dict[str, str] | None = None) -> Trace:
        rename = rename or {}
        cols = {rename.get(n, n): self.columns[n] for n in names}
        units = {rename.get(n, n): self.units.get(n, "") for n in names}
        return Trace(cols, units)

    def window(self, t0: float, t1: float) -> Trace:
        t = self.columns["t"]
        mask = (t >= t0) & (t < t1)
        return Trace({k: v[mask] for k, v in self.columns.items()}, self.units)

    def write_csv(self, path: Path) -> None:
        """Header row of ``name [unit]``, then one row per sample."""
        header = [f"{n} [{self.units[n]}]" if self.units.get(n) else n for n in self.names]
        data = np.column_stack([self.columns[n] for n in self.names])
        with open(path, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(header)
            writer.writerows(np.char.mod("%.9g", data).tolist())
