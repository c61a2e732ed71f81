"""What every experiment is: keys (settings) with units, variants, a run."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from ..errors import SettingError
from ..settings import Kind, Setting
from ..trace import Trace

Value = float | int | str | bool


def key(path: str, default: Value, unit: str, description: str, minimum: float | None = None,
        maximum: float | None = None, choices: tuple[str, ...] = ()) -> Setting:
    """An experiment's own key, as a :class:`Setting`: its kind is its default's (a str is a choice)."""
    kind: Kind = ("bool" if isinstance(default, bool) else "int" if isinstance(default, int)
                  else "float" if isinstance(default, float) else "choice")
    return Setting(path, kind, default, description, description, unit, minimum, maximum,
                   choices=tuple((c, c) for c in choices))


def common(duration_s: float) -> tuple[Setting, ...]:
    """The keys every experiment has (the control period is the rig's ``rig.sample_period_s``)."""
    return (
        key("duration", duration_s, "s", "simulated time", minimum=1e-3, maximum=3600.0),
        key("seed", 0, "", "seed of the sensor-noise generator", minimum=0),
    )


@dataclass(frozen=True)
class ExperimentResult:
    name: str
    params: dict[str, Value]
    traces: dict[str, Trace]
    #: One row per variant: metric name → value (SI units, named in the key).
    summary: dict[str, dict[str, float]]


@dataclass(frozen=True)
class Experiment:
    name: str
    title: str
    variants: tuple[str, ...]
    #: Its keys: the rig settings it varies (by their paths) and its own.
    parameters: tuple[Setting, ...]
    simulate: Callable[[Mapping[str, Value]], dict[str, Trace]]
    summarise: Callable[[dict[str, Trace], Mapping[str, Value]], dict[str, dict[str, float]]]
    #: Columns of each variant's CSV, in order; all in SI units.
    columns: tuple[str, ...]
    #: (column, label) pairs the figure shows, top to bottom.
    figure: tuple[tuple[str, str], ...] = field(default=())
    #: Units of columns whose unit depends on the loop (reference, error).
    units: tuple[tuple[str, str], ...] = field(default=())

    def defaults(self) -> dict[str, Value]:
        return {p.path: _scalar(p.default) for p in self.parameters}

    def describe(self) -> dict[str, dict[str, Any]]:
        return {p.path: {k: v for k, v in p.describe().items() if k != "path"} for p in self.parameters}

    def resolve(self, overrides: Mapping[str, Value] | None = None) -> dict[str, Value]:
        known = {p.path: p for p in self.parameters}
        values = self.defaults()
        for name, raw in (overrides or {}).items():
            if name not in known:
                raise SettingError(name, f"not a parameter of {self.name}; see `dynolab experiment "
                                          f"{self.name} --params`")
            values[name] = _scalar(known[name].parse(raw))
        return values

    def run(self, overrides: Mapping[str, Value] | None = None) -> ExperimentResult:
        params = self.resolve(overrides)
        try:
            traces = self.simulate(params)
        except SettingError:
            raise
        except ValueError as exc:
            raise SettingError("parameters", str(exc)) from exc
        summary = self.summarise(traces, params)
        units = dict(self.units)
        traces = {v: tr.select([c for c in self.columns if c in tr]) for v, tr in traces.items()}
        traces = {v: Trace(tr.columns, {**tr.units, **units}) for v, tr in traces.items()}
        return ExperimentResult(self.name, params, traces, summary)


def _scalar(value: object) -> Value:
    if not isinstance(value, float | int | str | bool):
        raise AssertionError(f"an experiment key holds one value, not {value!r}")
    return value
