"""Discrete-time controllers acting on the rig's measured signals."""

from .acfc import ACFCParams
from .afc import AFCParams
from .law import ControllerSpec
from .pid import PIDParams
from .repetitive import RCParams
from .row import KINDS, LOOPS
from .smc import SMCParams
from .spalc import SPALCParams

__all__ = ["ACFCParams", "AFCParams", "ControllerSpec", "KINDS", "LOOPS", "PIDParams", "RCParams",
           "SMCParams", "SPALCParams"]
