"""Discrete-time controllers acting on the rig's measured signals."""

from .acfc import ACFCParams
from .afc import AFCParams
from .pid import PIDParams
from .repetitive import RCParams
from .row import KINDS, LOOPS
from .smc import SMCParams
from .spalc import SPALCParams
from .spec import ControllerSpec

__all__ = ["ACFCParams", "AFCParams", "ControllerSpec", "KINDS", "LOOPS", "PIDParams", "RCParams",
           "SMCParams", "SPALCParams"]
