"""A setting's JSON Schema states the rule its own check applies: the one emitter every schema calls."""

from __future__ import annotations

import pytest

from sim.errors import SettingError
from sim.rigs import RIGS
from sim.settings import Setting

SETTINGS = [s for kind in RIGS.values() for s in kind.settings]
TYPES = {"float": "number", "int": "integer", "bool": "boolean", "choice": "string", "points": "array"}


def accepts(s: Setting, value: object) -> bool:
    try:
        s.check(value)
    except SettingError:
        return False
    return True


@pytest.mark.parametrize("s", SETTINGS, ids=lambda s: s.path)
def test_the_schema_leaf_accepts_at_its_bounds_what_check_accepts(s):
    leaf = s.json_schema()
    assert leaf["type"] == TYPES[s.kind] and leaf["title"] == s.label
    if s.kind == "choice":
        assert leaf["enum"] == list(s.choice_values)
    if s.kind not in ("float", "int"):
        return
    for name, bound in (("Minimum", s.minimum), ("Maximum", s.maximum)):
        exclusive = f"exclusive{name}" in leaf
        stated = leaf[f"exclusive{name}"] if exclusive else leaf[name.lower()]
        assert stated == bound
        assert accepts(s, bound) is not exclusive, (s.path, name)


def test_an_open_side_states_no_bound():
    s = Setting("duration_s", "float", 1.0, "Duration", "How long.", unit="s", minimum=0.0, exclusive_minimum=True)
    leaf = s.json_schema()
    assert leaf["exclusiveMinimum"] == 0.0
    assert not {"maximum", "exclusiveMaximum", "x-slider"} & set(leaf)
