"""Parameter dataclasses whose fields are rig settings: built from the settings, checked by their rules.

A rig's settings module declares each setting once, then says which
dataclass a group of them fills: ``declare(FractionalRigParams, SETTINGS,
"rig")`` (its parts too: ``rig.motor.*`` is :class:`MotorParams`). A
:class:`Declared` dataclass then checks every declared field by its
setting's rule however it is made, and names the field at fault by its own
name (``resistance_ohm``); :func:`build` makes one from a rig's values and
names the path from where it sits (``rig.motor.resistance_ohm``). Only what
no single range holds (two fields together) is checked by hand.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import MISSING, Field, fields, is_dataclass, replace
from typing import Any, ClassVar, TypeVar

from ..errors import SettingError, under
from .spec import Setting, Value

T = TypeVar("T")


class Declared:
    """A frozen parameter dataclass whose fields are checked by their settings' rules when it is made.

    It names a field at fault from its own name where it is declared
    (``motor.resistance_ohm``; a class declared in two places, a
    dynamometer's two machines, names the field alone). A subclass with
    checks of its own calls ``super().__post_init__()`` first and names its
    fields with :meth:`path_of`.
    """

    #: Field name → the setting whose rule it obeys; filled by :func:`declare`.
    declared: ClassVar[Mapping[str, Setting]] = {}
    #: The name it is declared under (``motor`` for ``rig.motor``), or "" if it sits in two places.
    declared_as: ClassVar[str] = ""
    #: Limits the model takes at any size, above (or below) their setting's range: a session is bounded
    #: by the setting, an oracle lifts the limit (an unsaturated PID, a DAC without range).
    open_above: ClassVar[tuple[str, ...]] = ()
    open_below: ClassVar[tuple[str, ...]] = ()

    def __post_init__(self) -> None:
        for name, setting in self.declared.items():
            try:
                setting.check(getattr(self, name))
            except SettingError as exc:
                raise SettingError(self.path_of(name), exc.reason) from None

    @classmethod
    def path_of(cls, name: str) -> str:
        return f"{cls.declared_as}.{name}" if cls.declared_as else name


def _rule(s: Setting) -> tuple[Any, ...]:
    return (s.kind, s.minimum, s.maximum, s.exclusive_minimum, s.exclusive_maximum, s.choice_values)


def _opened(s: Setting, below: bool, above: bool) -> Setting:
    if below:
        s = replace(s, minimum=-math.inf, exclusive_minimum=False)
    if above:
        s = replace(s, maximum=math.inf, exclusive_maximum=False)
    return s


def declare(cls: type, settings: Iterable[Setting], prefix: str) -> None:
    """``cls`` (and its parts, each under ``prefix.<field>``) obeys the settings directly under ``prefix``.

    A class that sits in two places (a dynamometer's two machines) must have
    one rule in both; two would be two truths.
    """
    settings = tuple(settings)
    if issubclass(cls, Declared):
        names = {f.name for f in fields(cls)}  # type: ignore[arg-type]
        own = {s.path[len(prefix) + 1:]: s for s in settings if s.path.startswith(prefix + ".")}
        rules = {n: _opened(s, n in cls.open_below, n in cls.open_above) for n, s in own.items() if n in names}
        before = cls.__dict__.get("declared")
        if before is not None and {n: _rule(s) for n, s in before.items()} != {n: _rule(s) for n, s in rules.items()}:
            raise AssertionError(f"{cls.__name__} is declared twice with different rules ({prefix})")
        cls.declared = rules
        leaf = prefix.rpartition(".")[2]
        cls.declared_as = leaf if before is None or cls.declared_as == leaf else ""
    for name, part in parts_of(cls).items():
        declare(part, settings, f"{prefix}.{name}")


def _default(f: Field[Any]) -> Any:
    if f.default is not MISSING:
        return f.default
    if f.default_factory is not MISSING:
        return f.default_factory()
    return None


def parts_of(cls: type) -> dict[str, type]:
    """The fields of a parameter dataclass that are parameter dataclasses themselves, by name: its parts."""
    out = {}
    for f in fields(cls):
        default = _default(f)
        if is_dataclass(default):
            out[f.name] = type(default)
    return out


def build(cls: type[T], values: Mapping[str, Value], prefix: str, **given: Any) -> T:
    """``cls`` from the settings under ``prefix``: each field ``f`` is the setting ``prefix.f``, each part
    built from the settings under ``prefix.<part>``. Errors name their whole path (``rig.motor.…``).

    ``given`` holds the fields that are not settings of their own (a field two
    settings share). A field whose setting ``values`` leaves out keeps its
    default (a grader's ideal run drops the LV gains).
    """
    with under(prefix.rpartition(".")[0]):
        return _make(cls, values, prefix, given)


def _make(cls: type[T], values: Mapping[str, Value], prefix: str, given: Mapping[str, Any]) -> T:
    """``cls`` at ``prefix``; what it raises is named from where it sits, one level up."""
    leaf = prefix.rpartition(".")[2]
    parts = parts_of(cls)
    kwargs = dict(given)
    for f in fields(cls):  # type: ignore[arg-type]
        path = f"{prefix}.{f.name}"
        if not f.init or f.name in given:
            continue
        if f.name in parts:
            with under(leaf):
                kwargs[f.name] = _make(parts[f.name], values, path, {})
        elif path in values:
            kwargs[f.name] = values[path]
    with under("" if getattr(cls, "declared_as", "") else leaf):
        return cls(**kwargs)
