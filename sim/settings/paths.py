"""A rig's values by dotted path (``controller.pid.kp``): flat and nested forms, the one mask of hidden
values, and typed reads that name the path at fault."""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from typing import Any

from ..errors import SettingError

Value = float | int | bool | str | tuple[tuple[float, float], ...]
Values = dict[str, Value]


def to_json(value: Value | None) -> Any:
    """A value as JSON holds it (points as lists)."""
    return [list(p) for p in value] if isinstance(value, tuple) else value


def flatten(data: Mapping[str, Any], leaves: Collection[str] | Sequence[str] = (),
            prefix: str = "") -> dict[str, Any]:
    """Dotted paths of a nested mapping; a path in ``leaves`` stops the descent (points lists)."""
    out: dict[str, Any] = {}
    for key, value in data.items():
        if not isinstance(key, str) or not key:
            raise SettingError(prefix or "setup", f"keys must be non-empty strings, got {key!r}")
        path = f"{prefix}.{key}" if prefix else key
        inner = flatten(value, leaves, path) if isinstance(value, Mapping) and path not in leaves else {path: value}
        # A path given twice (dotted and nested, as `{"a.b": 1, "a": {"b": 2}}`) is ambiguous: neither wins.
        twice = next((p for p in inner if p in out), None)
        if twice is not None:
            raise SettingError(twice, "given twice (once as a dotted path, once nested): give it once")
        out.update(inner)
    return out


def nest(values: Mapping[str, Value | None]) -> dict[str, Any]:
    """The nested form of flat values, as the API shows a setup."""
    out: dict[str, Any] = {}
    for path, value in values.items():
        node = out
        *parents, leaf = path.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = to_json(value)
    return out


def masked(setup: Mapping[str, Any], hidden: Collection[str], prefix: str = "") -> dict[str, Any]:
    """``setup`` (flat or nested) with the values at the ``hidden`` paths null.

    The one mask: a lab's student is shown their setup, its logged changes
    and the rig's parameters with their own values (theirs to measure) as null.
    """
    out: dict[str, Any] = {}
    for key, value in setup.items():
        path = f"{prefix}.{key}" if prefix else key
        out[key] = None if path in hidden else masked(value, hidden, path) if isinstance(value, Mapping) else value
    return out


def number(values: Mapping[str, Value], path: str) -> float:
    """The setting at ``path`` as a float; :class:`SettingError` naming ``path`` if it is not a number."""
    value = _get(values, path)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise SettingError(path, f"must be a number, got {value!r}")
    return float(value)


def whole(values: Mapping[str, Value], path: str) -> int:
    """The setting at ``path`` as an int; :class:`SettingError` naming ``path`` unless it is a whole number."""
    value = _get(values, path)
    if isinstance(value, bool) or not isinstance(value, int | float) or value != int(value):
        raise SettingError(path, f"must be a whole number, got {value!r}")
    return int(value)


def text(values: Mapping[str, Value], path: str) -> str:
    """The setting at ``path`` as a str (a choice); :class:`SettingError` naming ``path`` if it is not text."""
    value = _get(values, path)
    if not isinstance(value, str):
        raise SettingError(path, f"must be text, got {value!r}")
    return value


def _get(values: Mapping[str, Value], path: str) -> Value:
    try:
        return values[path]
    except KeyError:
        raise SettingError(path, "has no value in this setup") from None
