"""The typed accessors of a setup: the right type out, or a SettingError naming the path."""

from __future__ import annotations

import pytest

from sim.errors import SettingError
from sim.rigs import RIGS
from sim.settings import masked, nest, number, text, whole


def test_accessors_return_the_declared_types_of_a_real_setup():
    values = RIGS["fractional"].settings.validate({})
    assert number(values, "rig.motor.gain_rad_s_per_v") == pytest.approx(1.52)
    assert isinstance(whole(values, "rig.daq.bits"), int)
    assert text(values, "rig.velocity_source") in ("tach", "encoder", "ideal")
    assert number(values, "rig.daq.bits") == float(whole(values, "rig.daq.bits"))  # an int is a number too


@pytest.mark.parametrize(("fn", "value"), [(number, "tach"), (number, True), (whole, 2.5), (whole, False),
                                           (text, 3.0)])
def test_a_wrong_type_is_a_setting_error_at_its_path(fn, value):
    with pytest.raises(SettingError) as exc:
        fn({"rig.x": value}, "rig.x")
    assert exc.value.path == "rig.x" and repr(value) in exc.value.reason


def test_a_missing_path_is_a_setting_error_at_that_path():
    with pytest.raises(SettingError) as exc:
        number({}, "controller.pid.kp")
    assert exc.value.path == "controller.pid.kp"


def test_masked_nulls_the_hidden_paths_of_a_flat_or_a_nested_setup_and_nothing_else():
    values = RIGS["fractional"].settings.validate({})
    hidden = frozenset({"rig.motor.gain_rad_s_per_v", "rig.daq.bits"})
    flat = masked(values, hidden)
    assert {p for p, v in flat.items() if v is None} == hidden
    assert all(flat[p] == v for p, v in values.items() if p not in hidden)
    assert masked(nest(values), hidden) == nest(flat)
    assert masked(values, frozenset()) == values
