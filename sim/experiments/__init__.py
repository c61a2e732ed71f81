"""The published experiments, by name."""

from __future__ import annotations

from importlib import import_module

from ..errors import SettingError
from .base import Experiment, ExperimentResult

NAMES = ("afc", "rc", "acfc", "spalc", "smc", "lv-inertia", "lv-backlash")
_MODULES = {"afc": "afc", "rc": "rc", "acfc": "acfc", "spalc": "spalc", "smc": "smc",
            "lv-inertia": "lv_inertia", "lv-backlash": "lv_backlash"}


class UnknownExperiment(KeyError):
    def __init__(self, name: str):
        super().__init__(name)
        self.name = name

    def __str__(self) -> str:
        return f"no experiment {self.name!r}; choose one of {', '.join(NAMES)}"


def get(name: str) -> Experiment:
    if name not in _MODULES:
        raise UnknownExperiment(name)
    return import_module(f".{_MODULES[name]}", __name__).EXPERIMENT


def available() -> list[Experiment]:
    return [get(n) for n in NAMES]


__all__ = ["Experiment", "ExperimentResult", "NAMES", "SettingError", "UnknownExperiment",
           "available", "get"]
