"""The types of a sheet that name its rig's settings and columns, each checked by the rig's own declarations.

A sheet never restates a setting's range or kind: ``fixes``, a run's ``base``, a scenario's ``changes``
and each ``randomise`` entry are checked by the setting they name (:mod:`sim.rigs`, :mod:`sim.settings`),
and :func:`whole` checks a set of them together, as the rig would be built.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from sim.errors import SettingError
from sim.rigs import RIGS
from sim.settings import Setting, Value, flatten, number

from .schema_types import BAD, Reading, Type, is_number
from .sheet import Randomise
from .yamlmarks import join


class RigName(Type):
    text = " \\| ".join(f"`{name}`" for name in RIGS)

    def read(self, r: Reading, raw: Any, path: str) -> Any:
        if not isinstance(raw, str):
            r.issue(path, f"must be text, got {raw!r}")
            return BAD
        if raw not in RIGS:
            r.issue(path, f"unknown rig {raw!r}; one of {', '.join(RIGS)}")
            return BAD
        return raw


class Column(Type):
    """A recorded column of the sheet's rig (``velocity``)."""

    text = "a column of the rig"

    def read(self, r: Reading, raw: Any, path: str) -> Any:
        if r.rig is not None and raw not in r.rig.columns:
            r.issue(path, f"{raw!r} is not a column of the {r.rig.name} rig")
            return BAD
        return raw


class SettingPath(Type):
    """The dotted path of one setting of the sheet's rig (``reference.period_s``)."""

    text = "a setting of the rig (its dotted path)"

    def read(self, r: Reading, raw: Any, path: str) -> Any:
        if not isinstance(raw, str):
            r.issue(path, f"must be a setting's dotted path, got {raw!r}")
            return BAD
        if r.rig is not None and raw not in r.rig.settings.paths:
            r.issue(path, f"not a setting of the {r.rig.name} rig")
            return BAD
        return raw


class Settings(Type):
    """Settings of the sheet's rig, nested or as dotted paths; each checked by its declaration (flat paths)."""

    text = "settings of the rig (nested or dotted paths), each checked by its declaration"

    def read(self, r: Reading, raw: Any, path: str) -> Any:
        if not isinstance(raw, dict):
            r.issue(path, f"must be a mapping, got {raw!r}")
            return BAD
        rig = r.rig
        if rig is None or not raw:
            return {}
        try:
            flat = flatten(raw, rig.settings.paths)
        except SettingError as exc:
            r.issue(path, exc.reason)
            return BAD
        out: dict[str, Value] = {}
        for key, value in flat.items():
            try:
                setting = rig.settings[key]
            except KeyError:
                r.issue(join(path, key), f"not a setting of the {rig.name} rig")
                continue
            try:
                out[key] = setting.check(value)
            except SettingError as exc:
                r.issue(join(path, key), exc.reason)
        return out

    def build(self, value: Any) -> tuple[tuple[str, Value], ...]:
        return tuple(value.items())


RANDOMISE_FORMS = "must be one of {range: [lo, hi]}, {relative: r} or {choices: [...]}"


class _Wrong(ValueError):
    """One randomise entry's form is malformed; the message is the issue."""


def _draw(setting: Setting, kind: str, arg: Any) -> Randomise:
    """How ``setting`` varies by the form ``{kind: arg}``; a SettingError if it leaves the setting's range."""
    if kind == "choices":
        if not isinstance(arg, list) or not arg:
            raise _Wrong("must be a non-empty list")
        return Randomise(setting.path, "choices", choices=tuple(setting.check(c) for c in arg))
    if kind not in ("range", "relative"):
        raise _Wrong("must be range, relative or choices")
    if setting.kind not in ("float", "int"):
        raise _Wrong(f"a {setting.kind} setting varies by choices only")
    if kind == "range":
        if not (isinstance(arg, list) and len(arg) == 2 and all(is_number(a) for a in arg) and arg[0] < arg[1]):
            raise _Wrong("must be [lo, hi], two numbers with lo < hi")
        lo, hi = (number({setting.path: setting.check(a)}, setting.path) for a in arg)
        return Randomise(setting.path, "range", lo, hi)
    if not (is_number(arg) and 0 < arg < 1):
        raise _Wrong("must be a fraction between 0 and 1 (0.1 is ±10 %)")
    base = setting.default
    assert is_number(base)  # a float or int setting's default
    lo, hi = sorted((base * (1 - arg), base * (1 + arg)))
    setting.check(lo), setting.check(hi)
    return Randomise(setting.path, "range", lo, hi)


class Randomisations(Type):
    """``path: {range: [lo, hi]} | {relative: r} | {choices: [...]}`` for settings of the rig; read as Randomise."""

    text = "mapping of setting paths to `{range: [lo, hi]}` \\| `{relative: r}` \\| `{choices: [...]}`"

    def read(self, r: Reading, raw: Any, path: str) -> Any:
        if not isinstance(raw, dict):
            r.issue(path, f"must be a mapping, got {raw!r}")
            return BAD
        out: list[Randomise] = []
        rig = r.rig
        if rig is None:  # the rig's own issue is recorded: nothing to check these against
            return out
        for key, spec in raw.items():
            where = join(path, str(key))
            if str(key) not in rig.settings.paths:
                r.issue(where, f"not a setting of the {rig.name} rig")
            elif not isinstance(spec, dict) or len(spec) != 1:
                r.issue(where, RANDOMISE_FORMS)
            else:
                (kind, arg), = spec.items()
                try:
                    out.append(_draw(rig.settings[str(key)], str(kind), arg))
                except _Wrong as exc:
                    r.issue(join(where, str(kind)), str(exc))
                except SettingError as exc:
                    r.issue(join(where, str(kind)), f"leaves the setting's valid range: {exc.reason}")
        return out

    def build(self, value: Any) -> tuple[Randomise, ...]:
        return tuple(value)


def whole(r: Reading, values: Mapping[str, Value], path: str) -> dict[str, Value] | None:
    """Defaults + ``values`` checked together (the cross-checks of the rig's declarations) and built into a
    sim config; an issue at the setting at fault if ``values`` names it, else at ``path``."""
    rig = r.rig
    assert rig is not None
    try:
        full = rig.settings.validate(values)
        rig.config(full)
        return full
    except SettingError as exc:
        where = join(path, exc.path) if exc.path in values else path
        r.issue(where, f"{exc.path}: {exc.reason}" if where == path else exc.reason)
        return None
