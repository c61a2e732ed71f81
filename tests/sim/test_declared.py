"""The parameter dataclasses obey their settings' declarations: one rule, and the right path in every error."""

from __future__ import annotations

from dataclasses import fields

import pytest

from sim.errors import SettingError
from sim.rigs import RIGS
from sim.rigs.dynamic.params import DCMachineParams
from sim.rigs.fractional.brake import BrakeParams
from sim.settings.declared import Declared, parts_of


def _declared_classes(cls: type, prefix: str, out: dict[str, type]) -> dict[str, type]:
    out[prefix] = cls
    for name, part in parts_of(cls).items():
        _declared_classes(part, f"{prefix}.{name}", out)
    return out


#: Where each rig's config keeps the parameter dataclasses its settings build.
ROOTS = {"fractional": {"rig": "rig", "controller": "controller", "load.friction": "load.friction",
                        "load.state_periodic": "load.state_periodic", "load.pendulum": "load.pendulum"},
         "dynamic": {"rig": "rig", "lv": "controller.lv", "load": "load.inertia"}}


@pytest.mark.parametrize("rig", sorted(RIGS))
def test_every_field_with_a_setting_obeys_that_settings_rule(rig):
    kind = RIGS[rig]
    config = kind.config(kind.settings.defaults())
    paths = set(kind.settings.paths)
    classes: dict[str, type] = {}
    for attr, prefix in ROOTS[rig].items():
        obj = config
        for name in attr.split("."):
            obj = getattr(obj, name)
        _declared_classes(type(obj), prefix, classes)
    covered = set()
    for prefix, cls in classes.items():
        assert issubclass(cls, Declared), cls
        with_settings = {f.name for f in fields(cls) if f"{prefix}.{f.name}" in paths}
        assert with_settings and with_settings == set(cls.declared), (prefix, cls)
        covered |= {f"{prefix}.{n}" for n in with_settings}
    # Every number or choice of the rig outside its signals is some dataclass's field, so checked by its rule.
    signals = ("reference.", "load.profile.", "load.kind", "controller.kind")
    loose = {p for p in paths - covered if not p.startswith(signals) and not p.startswith("load.")}
    assert loose == set()


def test_a_bad_coil_time_constant_is_blamed_on_itself():
    # The hand-kept check this replaces blamed brake.rated_torque_nm.
    with pytest.raises(SettingError) as err:
        BrakeParams(coil_time_constant_s=0.0)
    assert err.value.path == "brake.coil_time_constant_s"
    kind = RIGS["fractional"]
    values = kind.settings.defaults()
    values["rig.brake.coil_time_constant_s"] = 0.0  # past validate, as a caller building its own values would
    with pytest.raises(SettingError) as err:
        kind.config(values)
    assert err.value.path == "rig.brake.coil_time_constant_s"


@pytest.mark.parametrize("machine", ["drive", "load"])
def test_a_part_that_sits_in_two_places_is_named_from_where_it_is_built(machine):
    kind = RIGS["dynamic"]
    values = kind.settings.defaults()
    values[f"rig.{machine}.resistance_ohm"] = -1.0
    with pytest.raises(SettingError) as err:
        kind.config(values)
    assert err.value.path == f"rig.{machine}.resistance_ohm"
    with pytest.raises(SettingError) as err:
        DCMachineParams(resistance_ohm=-1.0)
    assert err.value.path == "resistance_ohm"


def test_the_rule_is_the_declarations_own():
    setting = RIGS["fractional"].settings["rig.brake.coil_time_constant_s"]
    assert setting.maximum is not None
    BrakeParams(coil_time_constant_s=setting.maximum)
    with pytest.raises(SettingError, match=r"\(0, 10\] s"):
        BrakeParams(coil_time_constant_s=setting.maximum * 1.01)
