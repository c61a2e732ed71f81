"""The published experiments, registered by plain imports: one entry per experiment."""

from __future__ import annotations

from ..errors import SettingError
from . import acfc, afc, lv_backlash, lv_inertia, rc, smc, spalc
from .base import Experiment, ExperimentResult

EXPERIMENTS: dict[str, Experiment] = {e.name: e for e in (afc.EXPERIMENT, rc.EXPERIMENT, acfc.EXPERIMENT,
                                                          spalc.EXPERIMENT, smc.EXPERIMENT, lv_inertia.EXPERIMENT,
                                                          lv_backlash.EXPERIMENT)}
NAMES = tuple(EXPERIMENTS)


class UnknownExperiment(KeyError):
    def __init__(self, name: str):
        super().__init__(name)
        self.name = name

    def __str__(self) -> str:
        return f"no experiment {self.name!r}; choose one of {', '.join(NAMES)}"


def get(name: str) -> Experiment:
    try:
        return EXPERIMENTS[name]
    except KeyError:
        raise UnknownExperiment(name) from None


def available() -> list[Experiment]:
    return list(EXPERIMENTS.values())


__all__ = ["EXPERIMENTS", "Experiment", "ExperimentResult", "NAMES", "SettingError", "UnknownExperiment", "available",
           "get"]
