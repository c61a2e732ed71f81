"""The settings of a signal of time, declared once for every signal that has them.

``r(t) = offset + shape(t)``: constant: ``amplitude``; step: 0 before
``start_s``, ``amplitude`` after; square: ``amplitude`` for the first
``duty`` of each ``period_s``, else 0; sine: ``amplitude·sin(omega_rad_s·t
+ phase_rad)``; ramp: ``slope_per_s·(t − start_s)`` after ``start_s``;
chirp: ``amplitude·sin`` of a sweep from ``omega_rad_s`` to
``omega1_rad_s`` over ``duration_s`` from ``start_s``; table: straight
lines through ``points`` ``[t_s, value]``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from ..waveforms import MAX_TABLE, Waveform
from .spec import Setting, Value, When

SHAPES = (("constant", "Constant"), ("step", "Step"), ("square", "Square"), ("sine", "Sine"), ("ramp", "Ramp"),
          ("chirp", "Chirp"), ("table", "Table of points"))
#: Bounds that keep every number finite and far from overflow.
BIG = 1.0e6


@dataclass(frozen=True)
class SignalDefaults:
    """A signal's own defaults and teaching ranges (the shape rules are common)."""

    kind: str = "constant"
    amplitude: float = 0.0
    offset: float = 0.0
    start_s: float = 0.0
    period_s: float = 1.0
    duty: float = 0.5
    omega_rad_s: float = 1.0
    omega1_rad_s: float = 10.0
    duration_s: float = 10.0
    slope_per_s: float = 0.0
    #: The level a student is offered on the slider, ± this, in the signal's unit.
    level_span: float = 20.0
    valid_span: float = BIG
    shapes: tuple[str, ...] = field(default=tuple(k for k, _ in SHAPES))


def signal_settings(prefix: str, unit: str, name: str, d: SignalDefaults) -> tuple[Setting, ...]:
    """The settings of the signal at ``prefix`` (``reference``, ``load.profile``), in ``unit``."""

    def shape(*kinds: str) -> tuple[When, ...]:
        return (When(f"{prefix}.kind", kinds),)

    span, big = d.level_span, d.valid_span
    rate_unit = f"{unit}/s" if unit else "1/s"
    return (
        Setting(f"{prefix}.kind", "choice", d.kind, "Shape", f"The shape of the {name}.",
                choices=tuple(c for c in SHAPES if c[0] in d.shapes)),
        Setting(f"{prefix}.offset", "float", d.offset, "Offset", f"Added to the shape: the {name} before a step, "
                "the low level of a square.", unit, -big, big, slider=(-span, span)),
        Setting(f"{prefix}.amplitude", "float", d.amplitude, "Amplitude",
                "Size of the shape: a step goes from the offset to offset + this.", unit, -big, big,
                slider=(-span, span), when=shape("constant", "step", "square", "sine", "chirp")),
        Setting(f"{prefix}.start_s", "float", d.start_s, "Starts at", "Step time; ramp or chirp start.", "s",
                0.0, BIG, slider=(0.0, 30.0), when=shape("step", "ramp", "chirp")),
        Setting(f"{prefix}.period_s", "float", d.period_s, "Period", "Square wave period.", "s", 0.0, BIG,
                exclusive_minimum=True, slider=(0.1, 60.0), when=shape("square")),
        Setting(f"{prefix}.duty", "float", d.duty, "Duty", "Fraction of each period at offset + amplitude.", "",
                0.0, 1.0, exclusive_minimum=True, exclusive_maximum=True, slider=(0.05, 0.95), step=0.05,
                when=shape("square")),
        Setting(f"{prefix}.omega_rad_s", "float", d.omega_rad_s, "Frequency ω",
                "Sine frequency; the chirp's start frequency.", "rad/s", 0.0, BIG, slider=(0.0, 50.0),
                when=shape("sine", "chirp")),
        Setting(f"{prefix}.omega1_rad_s", "float", d.omega1_rad_s, "End frequency", "The chirp's end frequency.",
                "rad/s", 0.0, BIG, slider=(0.0, 100.0), when=shape("chirp")),
        Setting(f"{prefix}.phase_rad", "float", 0.0, "Phase", "Sine phase.", "rad", -BIG, BIG,
                slider=(-3.14, 3.14), when=shape("sine")),
        Setting(f"{prefix}.duration_s", "float", d.duration_s, "Sweep time", "How long the chirp sweeps.", "s",
                0.0, BIG, exclusive_minimum=True, slider=(0.5, 120.0), when=shape("chirp")),
        Setting(f"{prefix}.slope_per_s", "float", d.slope_per_s, "Slope", "Ramp slope.", rate_unit, -big, big,
                slider=(-10.0, 10.0), when=shape("ramp")),
        Setting(f"{prefix}.points", "points", (), "Points", f"[t_s, value] pairs, t_s ≥ 0, in any order (taken in "
                f"time order; two at one time are a jump) (value in {unit or 'the signal unit'}).", unit,
                when=shape("table"), max_items=MAX_TABLE),
    )


def check_signal(prefix: str, values: Mapping[str, Value]) -> None:
    from ..errors import SettingError

    if values[f"{prefix}.kind"] == "table" and not values[f"{prefix}.points"]:
        raise SettingError(f"{prefix}.points", f"a table needs 1 to {MAX_TABLE} [t_s, value] points")


def signal(prefix: str, v: Mapping[str, Value]) -> Waveform:
    """The :class:`Waveform` the settings at ``prefix`` describe."""

    def f(name: str) -> float:
        return float(v[f"{prefix}.{name}"])  # type: ignore[arg-type]

    a, o = f("amplitude"), f("offset")
    match v[f"{prefix}.kind"]:
        case "constant":
            return Waveform.constant(o + a)
        case "step":
            return Waveform.step(o + a, at_s=f("start_s"), initial=o)
        case "square":
            return Waveform.square(o, o + a, f("period_s"), f("duty"))
        case "sine":
            return Waveform.sine(a, f("omega_rad_s"), offset=o, phase_rad=f("phase_rad"))
        case "ramp":
            return Waveform.ramp(f("slope_per_s"), offset=o, start_s=f("start_s"))
        case "chirp":
            return Waveform("chirp", offset=o, level=a, start_s=f("start_s"), omega0_rad_s=f("omega_rad_s"),
                            omega1_rad_s=f("omega1_rad_s"), duration_s=f("duration_s"))
        case _:
            points = v[f"{prefix}.points"]
            assert isinstance(points, tuple)
            return Waveform.from_table([(t, o + y) for t, y in points])
