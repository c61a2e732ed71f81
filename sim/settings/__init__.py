"""How a setting is declared (:mod:`sim.settings.spec`), a rig's values by path (:mod:`sim.settings.paths`)
and a waveform's fields; each rig declares its own in its folder (``sim/rigs/<rig>/settings.py``)."""

from .paths import Value, Values, flatten, masked, nest, number, text, whole
from .spec import Kind, LoopUnit, Setting, SettingSet, When

__all__ = ["Kind", "LoopUnit", "Setting", "SettingSet", "Value", "Values", "When", "flatten", "masked", "nest",
           "number", "text", "whole"]
