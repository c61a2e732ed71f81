"""The pieces a lab sheet's model is declared with, and the one walker that reads any of them.

A :class:`Model` is one mapping of the front matter: its :class:`Key` s (name, type, required or
default, meaning, the dataclass field it fills) and the named rules that tie keys together. A type
reads one value: a scalar with its allowed values or range, a list of a type, a mapping of a
sub-model. :func:`read_model` walks a model over the parsed YAML and records an issue at the line of
every value that breaks a rule (:mod:`labs.yamlmarks` keeps the lines), then carries on, so one pass
shows the instructor everything; values it could not read are :data:`BAD`. Only a read without
issues is built (:meth:`Type.build`) into the sheet's dataclasses, so the rules always see plain
values and never half-built objects.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, TypeGuard

from sim.rigs import RIGS, RigKind

from .errors import SheetIssue
from .yamlmarks import Located, join


class _Bad:
    def __repr__(self) -> str:
        return "BAD"


#: What a value that broke a rule reads as: its issue is recorded, and the rules that need it skip.
BAD: Any = _Bad()


def is_number(x: Any) -> TypeGuard[int | float]:
    """A finite int or float, and not a bool (YAML's ``yes`` is no number)."""
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def ok(*values: Any) -> bool:
    """Every value was read: a rule over them can run."""
    return all(v is not BAD for v in values)


class Reading:
    """One sheet being read: where its values sit, the issues found so far, the top-level values read."""

    def __init__(self, doc: Located, file: str):
        self.doc = doc
        self.file = file
        self.issues: list[SheetIssue] = []
        #: The top-level mapping as it is read, key by key (a task's rules look up the sheet's rig and fixes).
        self.top: dict[str, Any] = {}

    @property
    def rig(self) -> RigKind | None:
        name = self.top.get("rig")
        return RIGS.get(name) if isinstance(name, str) else None

    def issue(self, path: str, message: str) -> None:
        self.issues.append(SheetIssue(self.file, self.doc.line(path), path or "front matter", message))


#: A rule over a mapping's values read: (the reading, the values by key, the mapping's path) → issues recorded.
Rule = Callable[[Reading, dict[str, Any], str], None]


class Type:
    """How one value is read (:meth:`read`, recording issues) and built (:meth:`build`) once the sheet is clean."""

    #: What the reference (docs/lab-sheets.md) says the value is.
    text = "any value"

    def read(self, r: Reading, raw: Any, path: str) -> Any:
        return raw

    def build(self, value: Any) -> Any:
        return value

    def models(self) -> tuple[Model, ...]:
        """The sub-models below this type (the reference documents each)."""
        return ()


@dataclass(frozen=True)
class Key:
    """One key of a mapping, declared once: the reader, the builder and the reference all read this."""

    name: str
    type: Type
    doc: str
    required: bool = False
    #: The value (as read) when the key is absent or null.
    default: Any = None
    #: How the reference writes a default that is not a plain value ("the field's name").
    default_text: str = ""
    #: The issue when a required key is absent, at the key's own path; else "missing field" at its mapping's.
    missing: str = ""
    #: The dataclass field the key fills ("" for its own name; "*" spreads a mapping of fields).
    field: str = ""


@dataclass(frozen=True)
class Model:
    """One mapping of the front matter: its keys, the rules across them, and what it builds."""

    name: str
    doc: str
    keys: tuple[Key, ...]
    rules: tuple[Rule, ...] = ()
    #: Builds the mapping's dataclass from its fields (keyword arguments); None: the mapping stays a dict.
    make: Callable[..., Any] | None = None
    #: A top-level key whose values stand in for the keys this mapping leaves out (a task's ``audit``).
    inherit: str = ""

    def key(self, name: str) -> Key:
        return next(k for k in self.keys if k.name == name)


def read_model(r: Reading, model: Model, data: Mapping[Any, Any], path: str,
               into: dict[str, Any] | None = None) -> dict[str, Any]:
    """The values of ``data`` by key (:data:`BAD` where a rule broke, the default where absent), rules run."""
    names = {k.name for k in model.keys}
    for key in data:
        if key not in names:
            r.issue(join(path, str(key)), f"unknown field; expected one of {', '.join(sorted(names))}")
    out = {} if into is None else into
    inherited = r.top.get(model.inherit) if model.inherit else None
    for k in model.keys:
        raw = data.get(k.name)
        if raw is None:
            if k.required:
                r.issue(join(path, k.name) if k.missing else path, k.missing or f"missing field {k.name!r}")
                out[k.name] = BAD
            elif isinstance(inherited, dict) and k.name in inherited:
                out[k.name] = inherited[k.name]
            else:
                out[k.name] = k.default
            continue
        out[k.name] = k.type.read(r, raw, join(path, k.name))
    for rule in model.rules:
        rule(r, out, path)
    return out


def build_model(model: Model, values: Mapping[str, Any]) -> Any:
    fields: dict[str, Any] = {}
    for k in model.keys:
        value = values[k.name]
        built = None if value is None else k.type.build(value)
        if k.field == "*":
            fields.update(built or {})
        else:
            fields[k.field or k.name] = built
    return model.make(**fields) if model.make else fields


class Text(Type):
    text = "text"

    def __init__(self, check: Callable[[str], bool] | None = None, why: str = "", text: str = "text"):
        self.check, self.why, self.text = check, why, text

    def read(self, r: Reading, raw: Any, path: str) -> Any:
        if not isinstance(raw, str):
            r.issue(path, f"must be text, got {raw!r}")
            return BAD
        if self.check is not None and not self.check(raw):
            r.issue(path, self.why)
            return BAD
        return raw


class TextOrWhole(Type):
    """Text, or a whole number read as its digits (``version: 1``)."""

    text = "text or a whole number"

    def read(self, r: Reading, raw: Any, path: str) -> Any:
        if not isinstance(raw, str | int) or isinstance(raw, bool):
            r.issue(path, f"must be text or a whole number, got {raw!r}")
            return BAD
        return raw

    def build(self, value: Any) -> str:
        return str(value)


class Number(Type):
    """A finite number, within ``[low, high]`` (``open`` ends excluded); ``why`` is the issue if not."""

    def __init__(self, low: float | None = None, high: float | None = None, *, open_low: bool = False,
                 open_high: bool = False, why: str = "", whole: bool = False):
        self.low, self.high, self.open_low, self.open_high, self.whole = low, high, open_low, open_high, whole
        self.why = why or f"must be {self.range_text()}"
        self.text = ("a whole number" if whole else "a number") + (f" {self.range_text()}" if self.range_text()
                                                                  else "")

    def range_text(self) -> str:
        lo, hi = self.low, self.high
        if lo is not None and hi is not None:
            return f"in {'(' if self.open_low else '['}{lo:g}, {hi:g}{')' if self.open_high else ']'}"
        if lo is not None:
            return f"{'>' if self.open_low else '≥'} {lo:g}"
        if hi is not None:
            return f"{'<' if self.open_high else '≤'} {hi:g}"
        return ""

    def inside(self, x: float) -> bool:
        lo, hi = self.low, self.high
        return not (lo is not None and (x <= lo if self.open_low else x < lo)
                    or hi is not None and (x >= hi if self.open_high else x > hi))

    def read(self, r: Reading, raw: Any, path: str) -> Any:
        if not is_number(raw) or self.whole and not isinstance(raw, int):
            r.issue(path, f"must be {'a whole number' if self.whole else 'a number'}, got {raw!r}")
            return BAD
        if not self.inside(raw):
            r.issue(path, self.why)
            return BAD
        return raw

    def build(self, value: Any) -> Any:
        return int(value) if self.whole else float(value)


class Flag(Type):
    text = "true or false"

    def read(self, r: Reading, raw: Any, path: str) -> Any:
        if not isinstance(raw, bool):
            r.issue(path, f"must be true or false, got {raw!r}")
            return BAD
        return raw


class OneOf(Type):
    """One of a few words, each with its meaning (the reference lists them)."""

    def __init__(self, meanings: Mapping[str, str]):
        self.meanings = dict(meanings)
        self.text = " \\| ".join(f"`{v}`" for v in self.meanings)

    def read(self, r: Reading, raw: Any, path: str) -> Any:
        if not isinstance(raw, str) or raw not in self.meanings:
            r.issue(path, f"must be one of {', '.join(self.meanings)}")
            return BAD
        return raw


class ListOf(Type):
    """A list of one type, at least ``min_items`` long; ``why`` is the issue when it is not a list or too short."""

    def __init__(self, item: Type, min_items: int = 0, why: str = ""):
        self.item, self.min_items = item, min_items
        self.why = why or (f"must be a list of at least {min_items}" if min_items else "must be a list")
        self.text = f"list of {item.text}" + (f" (≥ {min_items})" if min_items else "")

    def read(self, r: Reading, raw: Any, path: str) -> Any:
        if not isinstance(raw, list) or len(raw) < self.min_items:
            r.issue(path, self.why)
            return BAD
        return [self.item.read(r, x, join(path, i)) for i, x in enumerate(raw)]

    def build(self, value: Any) -> tuple[Any, ...]:
        return tuple(self.item.build(x) for x in value)

    def models(self) -> tuple[Model, ...]:
        return self.item.models()


class Sub(Type):
    """A mapping of a sub-model (null reads as the empty mapping)."""

    def __init__(self, model: Model):
        self.model = model
        self.text = f"mapping: {model.name}"

    def read(self, r: Reading, raw: Any, path: str) -> Any:
        if not isinstance(raw, dict):
            r.issue(path, f"must be a mapping, got {raw!r}")
            return BAD
        return read_model(r, self.model, raw, path)

    def build(self, value: Any) -> Any:
        return build_model(self.model, value)

    def models(self) -> tuple[Model, ...]:
        return (self.model,)


class Named(Type):
    """A mapping whose keys are names the sheet chooses (answer fields, metric arguments), each of one type."""

    def __init__(self, item: Type, min_items: int = 0, why: str = "", build: Callable[[dict[str, Any]], Any]
                 | None = None):
        self.item, self.min_items, self.why, self.make = item, min_items, why, build
        self.text = f"mapping of names to {item.text}"

    def read(self, r: Reading, raw: Any, path: str) -> Any:
        if not isinstance(raw, dict):
            r.issue(path, f"must be a mapping, got {raw!r}")
            return BAD
        if len(raw) < self.min_items:
            r.issue(path, self.why)
            return BAD
        return {str(k): self.item.read(r, v, join(path, str(k))) for k, v in raw.items()}

    def build(self, value: Any) -> Any:
        built = {k: self.item.build(v) for k, v in value.items()}
        return self.make(built) if self.make else built

    def models(self) -> tuple[Model, ...]:
        return self.item.models()


@dataclass(frozen=True)
class Variant:
    """One form of a :class:`OneKey` value (``submit: {answer: …}``): its type and meaning."""

    type: Type
    doc: str


class OneKey(Type):
    """A mapping of exactly one key naming the form (``{relative: 0.1}``); read as (form, value)."""

    def __init__(self, variants: Mapping[str, Variant], why: str, unknown: str,
                 build: Callable[[str, Any], Any] | None = None):
        self.variants, self.why, self.unknown, self.make = dict(variants), why, unknown, build
        self.text = "one of " + ", ".join(f"`{{{v}: …}}`" for v in self.variants)

    def read(self, r: Reading, raw: Any, path: str) -> Any:
        if not isinstance(raw, dict) or len(raw) != 1:
            r.issue(path, self.why)
            return BAD
        (form, value), = raw.items()
        where = join(path, str(form))
        variant = self.variants.get(form)
        if variant is None:
            r.issue(where, self.unknown)
            return BAD
        if value is None and isinstance(variant.type, Sub):
            value = {}
        got = variant.type.read(r, value, where)
        return BAD if got is BAD else (form, got)

    def build(self, value: Any) -> Any:
        form, got = value
        built = self.variants[form].type.build(got)
        return self.make(form, built) if self.make else (form, built)

    def models(self) -> tuple[Model, ...]:
        return tuple(m for v in self.variants.values() for m in v.type.models())
