"""How a setting is declared (:mod:`sim.settings.spec`) and a waveform's fields; each rig declares its own
in its folder (``sim/rigs/<rig>/settings.py``)."""

from .spec import LoopUnit, Setting, SettingSet, Value, Values, When, flatten, masked, nest, number, text, whole

__all__ = ["LoopUnit", "Setting", "SettingSet", "Value", "Values", "When", "flatten", "masked", "nest", "number",
           "text", "whole"]
