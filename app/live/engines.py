"""The small interface between live sessions and sim's batched engines.

An :class:`Engine` is one kind of rig: its setup schema (what the API
accepts), the translation of a setup to the sim config, and its batch
class. A batch (``sim.FractionalBatch``, ``sim.dynamic.DynamicBatch``)
keeps every session in a row of a few arrays, ``configs[i]`` alongside, and
offers ``configure(i, cfg)``, ``reset(i)``, ``advance(n)`` and
``faulted()``. The engine names those arrays (``row_arrays``), which is all
the live layer needs to move sessions between batches: the scheduler steps
one batch per (rig, sample period) holding exactly the running sessions,
and a stopped session keeps its state in a one-row batch of its own.
"""

from __future__ import annotations

import copy
import importlib
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, Protocol

import numpy as np
from pydantic import ValidationError

from ..errors import InvalidInput, field_of
from .waveform import SetupModel

RIGS = ("fractional", "dynamic")


class Batch(Protocol):
    configs: list[Any]

    @property
    def n_sessions(self) -> int: ...

    def configure(self, i: int, config: Any) -> None: ...

    def reset(self, i: int) -> None: ...

    def advance(self, n_steps: int, out: np.ndarray | None = None) -> np.ndarray: ...

    def faulted(self) -> np.ndarray: ...


class Engine:
    """One kind of rig. Subclasses set the class attributes and the four methods."""

    rig: ClassVar[str]
    columns: ClassVar[tuple[str, ...]]
    setup_model: ClassVar[type[SetupModel]]
    row_arrays: ClassVar[tuple[str, ...]]
    #: Row arrays whose width may differ between batches (zero-padded on stacking).
    padded_arrays: ClassVar[tuple[str, ...]] = ()

    def build(self, setup: Any) -> Any:
        """The sim config for ``setup``; raise :class:`InvalidInput` naming the field."""
        raise NotImplementedError

    def sample_period_s(self, setup: Any) -> float:
        raise NotImplementedError

    def new_batch(self, configs: Sequence[Any], rng: np.random.Generator) -> Batch:
        raise NotImplementedError

    def units(self, setup: Any) -> dict[str, str]:
        raise NotImplementedError

    def defaults(self) -> dict[str, Any]:
        return self.setup_model().model_dump()

    def validate(self, data: Mapping[str, Any]) -> SetupModel:
        """Validate a whole setup; errors name the field, e.g. ``controller.kp``."""
        try:
            return self.setup_model.model_validate(dict(data))
        except ValidationError as exc:
            err = exc.errors()[0]
            field = field_of(err.get("loc", ()))
            message = f"{field}: {err['msg']}" if field else err["msg"]
            raise InvalidInput(message, field=field, code="validation") from exc

    def take(self, batch: Batch, rows: Sequence[int]) -> Batch:
        """A new batch of ``rows`` of ``batch``, their state carried over."""
        idx = np.asarray(rows, dtype=np.intp)
        new = copy.copy(batch)
        for name in self.row_arrays:
            setattr(new, name, getattr(batch, name)[idx].copy())
        new.configs = [batch.configs[i] for i in rows]
        return new

    def stack(self, batches: Sequence[Batch]) -> Batch:
        """One batch holding every row of ``batches``, in order."""
        new = copy.copy(batches[0])
        for name in self.row_arrays:
            arrays = [getattr(b, name) for b in batches]
            if name in self.padded_arrays:
                width = max(a.shape[1] for a in arrays)
                arrays = [np.pad(a, ((0, 0), (0, width - a.shape[1]))) if a.shape[1] < width else a
                          for a in arrays]
            setattr(new, name, np.concatenate(arrays))
        new.configs = [c for b in batches for c in b.configs]
        return new


_ADAPTERS = {"fractional": "app.live.fractional:FractionalEngine", "dynamic": "app.live.dynamic:DynamicEngine"}


def load_engines() -> tuple[dict[str, Engine], dict[str, str]]:
    """The engines this install can run, and why each other rig cannot."""
    engines: dict[str, Engine] = {}
    missing: dict[str, str] = {}
    for rig, target in _ADAPTERS.items():
        module, _, name = target.partition(":")
        try:
            engines[rig] = getattr(importlib.import_module(module), name)()
        except ImportError as exc:
            missing[rig] = f"the {rig} rig is not available on this server ({exc})"
    return engines, missing
