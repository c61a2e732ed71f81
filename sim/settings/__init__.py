"""Every setting of every rig, declared once: see :mod:`sim.settings.spec`."""

from .spec import LoopUnit, Setting, SettingSet, Value, Values, When, flatten, nest, number, text, whole

__all__ = ["LoopUnit", "Setting", "SettingSet", "Value", "Values", "When", "flatten", "nest", "number", "text",
           "whole"]
