"""The kinds of rig, registered by plain imports: one entry per rig, everything about it.

Each rig has its folder (:mod:`sim.rigs.fractional`, :mod:`sim.rigs.dynamic`). A
:class:`RigKind` joins a rig's declared settings (its ``settings`` module) to
what runs it: the config its settings build, the batch that steps it
(:mod:`sim.batch`), and its columns with their units.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..settings import SettingSet, Value, Values
from .dynamic import batch as D
from .dynamic import settings as DS
from .fractional import batch as F
from .fractional import settings as FS


@dataclass(frozen=True)
class RigKind:
    name: str
    title: str
    #: The rig in a few words (the pages' rig menu, a new session's name, a lab's head): the title is a
    #: sentence that clips an 800 px menu.
    short_name: str
    settings: SettingSet
    #: Validated values → the sim config of one session (raises SettingError naming the path).
    config: Callable[[Mapping[str, Value]], Any]
    #: configs, rng → a batch (:mod:`sim.batch`'s interface; a rig's batch joins only its own kind).
    batch: Callable[[Sequence[Any], np.random.Generator], Any]
    columns: tuple[str, ...]
    units: Mapping[str, str]
    #: Samples of memory a row's controller keeps (repetitive control's period), for grouping rows.
    memory_samples: Callable[[Any], int] = lambda config: 0

    def validate(self, changes: Mapping[str, Any], base: Mapping[str, Value] | None = None) -> Values:
        return self.settings.validate(changes, base)

    def column_units(self, values: Mapping[str, Value]) -> dict[str, str]:
        """Each column's unit for these settings: ``loop unit`` resolved to rad/s, rad or V."""
        loop = self.settings.loop_unit_of(values)
        return {c: self.units.get(c, "").replace("loop unit", loop) for c in self.columns}

    def sample_period_s(self, values: Mapping[str, Value]) -> float:
        value = values["rig.sample_period_s"]
        assert isinstance(value, float)
        return value


FRACTIONAL = RigKind("fractional", "Fractional-horsepower dynamometer (DC motor + hysteresis brake)",
                     "Motor + brake", FS.SETTINGS, FS.session_config, F.FractionalBatch, F.COLUMNS, F.UNITS,
                     lambda c: c.controller.memory_len(c.rig.sample_period_s))
DYNAMIC = RigKind("dynamic", "Dynamic dynamometer (drive + LV-controlled load machine)", "Two machines (LV)",
                  DS.SETTINGS, DS.session_config, D.DynamicBatch, D.COLUMNS, D.UNITS)

RIGS: dict[str, RigKind] = {r.name: r for r in (FRACTIONAL, DYNAMIC)}
