"""What every experiment is: named parameters with units, variants, a run."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from ..errors import SettingError
from ..settings.spec import Setting
from ..trace import Trace

Value = float | int | str | bool


@dataclass(frozen=True)
class Parameter:
    key: str
    default: Value
    unit: str
    description: str
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] = ()
    #: A rig setting: checked by its declaration's rule, as the API and the page check it.
    setting: Setting | None = None

    @classmethod
    def of(cls, setting: Setting, default: Value | None = None) -> Parameter:
        """The experiment key of a rig setting: its path, its rule, the experiment's default."""
        value = setting.check(setting.default if default is None else default)
        if isinstance(value, tuple):
            raise AssertionError(f"{setting.path}: a list setting is no experiment key")
        return cls(setting.path, value, setting.unit, setting.description, setting.minimum, setting.maximum,
                   setting.choice_values, setting)

    def parse(self, raw: Value) -> Value:
        """Coerce a value (often a CLI string) to the default's type and check it."""
        kind = type(self.default)
        if self.setting is not None and self.setting.kind == "float" and kind is int:
            kind = float
        try:
            if kind is bool:
                value: Value = raw if isinstance(raw, bool) else str(raw).lower() in ("1", "true", "yes", "on")
                if not isinstance(raw, bool) and str(raw).lower() not in ("1", "0", "true", "false", "yes", "no",
                                                                           "on", "off"):
                    raise ValueError
            elif kind is int:
                value = int(raw)
            elif kind is float:
                value = float(raw)
            else:
                value = str(raw)
        except (TypeError, ValueError):
            raise SettingError(self.key, f"expected a {kind.__name__}, got {raw!r}") from None
        if self.setting is not None:
            checked = self.setting.check(value)
            assert not isinstance(checked, tuple)
            return checked
        if isinstance(value, float) and value != value:
            raise SettingError(self.key, "NaN is not a value")
        if self.choices and value not in self.choices:
            raise SettingError(self.key, f"must be one of {', '.join(self.choices)}, got {value!r}")
        if self.minimum is not None and isinstance(value, int | float) and value < self.minimum:
            raise SettingError(self.key, f"must be ≥ {self.minimum} {self.unit}".rstrip())
        if self.maximum is not None and isinstance(value, int | float) and value > self.maximum:
            raise SettingError(self.key, f"must be ≤ {self.maximum} {self.unit}".rstrip())
        return value

    def describe(self) -> dict[str, Any]:
        if self.setting is not None:
            declared = self.setting.describe()
            del declared["path"]
            return {**declared, "default": self.default}
        out: dict[str, Any] = {"default": self.default, "unit": self.unit, "description": self.description}
        if self.choices:
            out["choices"] = list(self.choices)
        if self.minimum is not None:
            out["minimum"] = self.minimum
        if self.maximum is not None:
            out["maximum"] = self.maximum
        return out


def common(duration_s: float) -> tuple[Parameter, ...]:
    """The keys every experiment has (the control period is the rig's ``rig.sample_period_s``)."""
    return (
        Parameter("duration", duration_s, "s", "simulated time", minimum=1e-3, maximum=3600.0),
        Parameter("seed", 0, "", "seed of the sensor-noise generator", minimum=0),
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
    parameters: tuple[Parameter, ...]
    simulate: Callable[[Mapping[str, Value]], dict[str, Trace]]
    summarise: Callable[[dict[str, Trace], Mapping[str, Value]], dict[str, dict[str, float]]]
    #: Columns of each variant's CSV, in order; all in SI units.
    columns: tuple[str, ...]
    #: (column, label) pairs the figure shows, top to bottom.
    figure: tuple[tuple[str, str], ...] = field(default=())
    #: Units of columns whose unit depends on the loop (reference, error).
    units: tuple[tuple[str, str], ...] = field(default=())

    def defaults(self) -> dict[str, Value]:
        return {p.key: p.default for p in self.parameters}

    def describe(self) -> dict[str, dict[str, Any]]:
        return {p.key: p.describe() for p in self.parameters}

    def resolve(self, overrides: Mapping[str, Value] | None = None) -> dict[str, Value]:
        known = {p.key: p for p in self.parameters}
        values = self.defaults()
        for key, raw in (overrides or {}).items():
            if key not in known:
                raise SettingError(key, f"not a parameter of {self.name}; see `dynolab experiment "
                                          f"{self.name} --params`")
            values[key] = known[key].parse(raw)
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
